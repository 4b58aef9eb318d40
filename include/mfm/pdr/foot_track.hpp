#pragma once
/// @file pdr/foot_track.hpp
/// The foot-mounted INS (core foot_ins.hpp: Eq. 8 mechanisation, SHOE stance detector, zero-velocity
/// updates) over a whole foot IMU stream: the track from which the survey poses are taken.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "mfm/foot_ins.hpp"
#include "mfm/io/recording.hpp"

namespace mfm::pdr {

/// Pose of the foot IMU at the start: time, position and attitude (body axes of the foot IMU:
/// x toe, y left, z up when flat). The velocity is taken as zero (the foot at rest).
struct FootInitialPose {
  double t_s = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d C_b_n = Eigen::Matrix3d::Identity();
};

struct FootInsOptions {
  FootInsParams<double> params;
  FootInsInitialSigmas<double> initial_sigmas;
};

/// The state after one foot IMU sample.
struct FootTrackEpoch {
  double t_s = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_n_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_b_n = Eigen::Quaterniond::Identity();
  bool stance = false;            ///< SHOE declared stance at this sample
  bool gap = false;               ///< the interval before this sample was a gap (not integrated)
  Eigen::Vector3d p_sigma_m = Eigen::Vector3d::Zero();  ///< sqrt of the position covariance's diagonal [m]
};

struct FootTrack {
  std::vector<FootTrackEpoch> epochs;  ///< one per sample processed, in input order
  long stance_epochs = 0;              ///< samples declared stance
  long zupts_applied = 0;              ///< stance updates accepted
  long gaps = 0;                       ///< gaps met (intervals > max_gap_s or <= 0)
  long invalid_samples = 0;            ///< non-finite samples ignored (not in `epochs`)
  long skipped_before_start = 0;       ///< samples before the initial pose's time (not processed)
  /// Fraction of processed samples declared stance.
  double stance_fraction() const {
    return epochs.empty() ? 0.0 : static_cast<double>(stance_epochs) / static_cast<double>(epochs.size());
  }
};

/// Runs the foot INS over `foot_imu` from `init`. Samples earlier than init.t_s - max_gap_s are
/// skipped (the pose refers to a later time); the first sample processed starts the integration.
/// Throws std::invalid_argument for an empty stream, no sample at or after the initial time,
/// non-finite or non-rotation initial pose, or invalid options.
FootTrack run_foot_ins(const std::vector<io::ImuSample>& foot_imu, const FootInitialPose& init,
                       const FootInsOptions& options = {});

/// The initial pose from the recording's true foot pose (simulation): its first truth_foot sample.
/// Throws std::invalid_argument if the recording has no truth_foot.
FootInitialPose initial_pose_from_truth(const io::Recording& rec);

/// The initial pose of a foot at rest: attitude from the mean specific force of the samples in
/// the first `still_s` seconds (foot_attitude_at_rest: roll and pitch levelled, toe yaw given as
/// ENU yaw [rad]), time of the last of them, position as given. Throws std::invalid_argument if
/// the stream is empty or the samples do not look still (|mean f| more than 0.3 m/s^2 from g or
/// gyro RMS over 0.05 rad/s) or the attitude is undefined.
FootInitialPose initial_pose_at_rest(const std::vector<io::ImuSample>& foot_imu, const Eigen::Vector3d& p_n_m,
                                     double toe_yaw_rad, double still_s = 1.0);

}  // namespace mfm::pdr
