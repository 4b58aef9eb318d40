#pragma once
/// @file pdr/pdr_run.hpp
/// The phone PDR (core pdr.hpp) over a whole recording: what `mfm_locate --mode pdr` runs, and the
/// start of every mode (the phone's own heading). Reads only the phone's own streams (acc, gyro, and for the heading
/// prior orientation or mag); never landmarks, reference poses or truth.

#include <Eigen/Core>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/locator.hpp"
#include "mfm/pdr.hpp"

namespace mfm::pdr {

/// Where the initial heading comes from when the caller does not give one.
enum class HeadingSource {
  Auto,          ///< the phone's orientation estimate if recorded, else its magnetometer
  Orientation,   ///< the phone's orientation estimate (Android rotation vector) at the start time
  Magnetometer,  ///< the magnetometer with the filter's tilt at the start time (bias as recorded)
  None           ///< no heading: unknown (sigma pi), for a start that finds it (HypothesisBank)
};

/// Where, when and with which heading a walk starts (the library's side of LocatorStart: the
/// heading may come from the phone's own sensors before the start).
struct StartOptions {
  /// Start of the output: the position (and heading) below hold at this time [s]. Default: the
  /// first epoch after the initial alignment. The filter runs (aligns, learns the gyro bias) from
  /// the recording's first sample on in either case.
  std::optional<double> start_time_s;
  Eigen::Vector2d start_xy_m = Eigen::Vector2d::Zero();  ///< x east, y north [m]
  /// False: the start position is unknown (matching modes: anywhere on the map, the whole-floor
  /// start of match::run_mfm; start_xy_m and start_sigma_m are then not used).
  bool position_known = true;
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
};

struct PdrRunOptions : StartOptions {
  PdrParams<double> params;
  double output_rate_hz = 10.0;   ///< rate of the output epochs (at most the IMU rate)
};

/// One output epoch (the core Locator's).
using TrackEpoch = LocatorEpoch<double>;

struct PdrTrack {
  std::vector<TrackEpoch> epochs;
  PdrCounters counters;
  ImuSyncCounters sync;
  double aligned_at_s = 0;        ///< time of the initial alignment [s]
  double start_time_s = 0;        ///< time of the first output epoch [s]
  double start_heading_rad = 0;   ///< the heading applied at the start
  std::string heading_source;     ///< "caller", "orientation" or "magnetometer"
};

/// The start of a Locator over `rec` from `options`: when no heading is given, the phone's own
/// heading at the start time (its orientation estimate or magnetometer, averaged over
/// heading_prior_window_s against the PDR's heading), found by running the PDR up to the start.
/// Sets `source` ("caller", "orientation", "magnetometer" or "none"). Throws std::invalid_argument as
/// run_pdr().
LocatorStart<double> locator_start(const io::Recording& rec, const PdrParams<double>& params, const StartOptions& options,
                                   std::string* source);

/// Runs the PDR over `rec` (a Locator in the Pdr mode, match/mfm_run.hpp). Throws
/// std::invalid_argument on an unusable recording (no accelerometer or gyroscope samples, start
/// time outside the recording, the phone never aligned, no heading source when one is needed)
/// with a message naming the cause.
PdrTrack run_pdr(const io::Recording& rec, const PdrRunOptions& options);

}  // namespace mfm::pdr
