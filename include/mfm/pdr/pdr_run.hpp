#pragma once
/// @file pdr/pdr_run.hpp
/// The phone PDR (core pdr.hpp) over a whole recording, and its trajectory file: what
/// `mfm_locate --mode pdr` runs. Reads only the phone's own streams (acc, gyro, and for the heading
/// prior orientation or mag); never landmarks, reference poses or truth.

#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/pdr.hpp"

namespace mfm::pdr {

/// Where the initial heading comes from when the caller does not give one.
enum class HeadingSource {
  Auto,          ///< the phone's orientation estimate if recorded, else its magnetometer
  Orientation,   ///< the phone's orientation estimate (Android rotation vector) at the start time
  Magnetometer   ///< the magnetometer with the filter's tilt at the start time (bias as recorded)
};

struct PdrRunOptions {
  PdrParams<double> params;
  /// Start of the output: the position (and heading) below hold at this time [s]. Default: the
  /// first epoch after the initial alignment. The filter runs (aligns, learns the gyro bias) from
  /// the recording's first sample on in either case.
  std::optional<double> start_time_s;
  Eigen::Vector2d start_xy_m = Eigen::Vector2d::Zero();  ///< x east, y north [m]
  double start_sigma_m = 0.0;                            ///< its standard deviation [m]
  /// Device heading at the start (ENU yaw, frames.hpp device_heading) [rad]; if empty, from the
  /// phone (heading_source) with heading_prior_sigma_rad.
  std::optional<double> start_heading_rad;
  double start_heading_sigma_rad = 5.0 * kDegToRad<double>;
  HeadingSource heading_source = HeadingSource::Auto;
  double heading_prior_sigma_rad = 20.0 * kDegToRad<double>;
  /// The phone's heading is averaged over this long before the start [s]: the circular mean of
  /// its difference from the PDR's own (gyro-propagated) heading, so the hand's sway and short
  /// local disturbances of the building's field average out. 0: the one sample at the start.
  double heading_prior_window_s = 2.0;
  double declination_rad = 0.0;   ///< magnetic declination (east positive) for the phone's heading
  double output_rate_hz = 10.0;   ///< rate of the output epochs (at most the IMU rate)
};

/// What a layer on top of the PDR (the magnetic matching, match/mfm_run.hpp) says of an epoch.
struct EpochNote {
  std::string match = "none";  ///< match state at this epoch (e.g. "matched", "coasting"); "none": no matching
  double match_score = std::numeric_limits<double>::quiet_NaN();  ///< of the latest match (DTW cost) [uT^2]
  /// Added to the PDR position in the output (the mfm mode's matched position without feedback).
  Eigen::Vector2d offset_xy_m = Eigen::Vector2d::Zero();
  /// The note reports an event of this epoch (a match attempt): it reaches the next output epoch
  /// even if this epoch is not output (the output rate is below the IMU rate).
  bool event = false;
};

/// Called at every IMU epoch from the start on, after the PDR has taken it and before the output
/// snapshot; may update the PDR (e.g. Pdr::apply_position_fix) and fills the note of the epoch.
using EpochHook = std::function<void(Pdrd& pdr, double t_s, PdrMotion motion, EpochNote* note)>;

/// One output epoch.
struct PdrTrackEpoch {
  double t_s = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  double heading_rad = 0;        ///< device heading, ENU yaw [rad]
  double heading_sigma_rad = 0;
  double sigma_m = 0;            ///< horizontal position sigma: sqrt of the largest eigenvalue of P_xy [m]
  Eigen::Matrix2d P_xy_m2 = Eigen::Matrix2d::Zero();
  double step_scale = 1;         ///< the filter's step-length scale s
  Eigen::Matrix3d C_b_n = Eigen::Matrix3d::Identity();  ///< the filter's attitude, body (phone) to n
  PdrMotion motion = PdrMotion::Aligning;
  EpochNote note;                ///< from the epoch hook (defaults without one)
};

struct PdrTrack {
  std::vector<PdrTrackEpoch> epochs;
  PdrCounters counters;
  ImuSyncCounters sync;
  double aligned_at_s = 0;        ///< time of the initial alignment [s]
  double start_time_s = 0;        ///< time of the first output epoch [s]
  double start_heading_rad = 0;   ///< the heading applied at the start
  std::string heading_source;     ///< "caller", "orientation" or "magnetometer"
};

/// Runs the PDR over `rec`. Throws std::invalid_argument on an unusable recording (no accelerometer
/// or gyroscope samples, start time outside the recording, the phone never aligned, no heading
/// source when one is needed) with a message naming the cause.
/// `hook` (may be empty) is called at every epoch from the start on (see EpochHook); the output
/// epochs carry its latest note, their position offset by the note's offset_xy_m.
PdrTrack run_pdr(const io::Recording& rec, const PdrRunOptions& options, const EpochHook& hook = {});

/// The name of a motion state in files ("aligning", "still", "walking", "moving").
const char* motion_name(PdrMotion m);

/// Writes the trajectory CSV (docs/formats.md, "Trajectory file"): t_s, x_m, y_m, then lat_deg,
/// lon_deg if `origin` is given, heading_deg (compass, clockwise from north), heading_sigma_deg,
/// sigma_m, step_scale, mode (`mode_name`), motion, match, match_score. Atomic; an existing file is an error unless
/// `overwrite`.
void write_track_csv(const PdrTrack& track, const std::filesystem::path& path, const std::string& mode_name,
                     const std::optional<io::GeodeticOrigin>& origin, bool overwrite);

}  // namespace mfm::pdr
