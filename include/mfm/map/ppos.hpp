#pragma once
/// @file map/ppos.hpp
/// P-POS survey poses (paper Section IV-A): the foot-mounted INS (pdr/foot_track.hpp: SHOE + ZUPT)
/// held to the recording's sparse control points (its landmarks) by a batch smoother (Ceres), then
/// carried to the phone by a lever arm taken at one gait phase (mid-stance), with the phone's own
/// INS attitude (the phone PDR's filter) turned about the vertical onto the smoothed walking direction.
///
/// Smoother (one node per stance phase of the foot track, at its middle epoch):
///   unknowns   per node k: (x_k, y_k) of the foot [m] and a heading correction theta_k [rad] (a
///              rotation about the vertical of the foot INS, which starts with toe yaw 0); one
///              lever arm (forward, left) [m] from the foot at mid-stance to the phone, in the
///              walking-direction frame, with a prior.
///   factors    stride: (p_{k+1} - p_k) - R(theta_mid) d_ins_k, sigma stride_sigma_m (+ a part
///              proportional to the stride and the gap speed over gaps of the foot track);
///              heading random walk: theta_{k+1} - theta_k, sigma heading_walk_radprs sqrt(dt);
///              control point j at time t_j: phone(t_j) - c_j, sigma control_sigma_m, Cauchy loss;
///              lever-arm prior.
///   outliers   a control point whose final residual exceeds flag_sigmas * control_sigma_m is flagged.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/pdr/foot_track.hpp"
#include "mfm/pdr/pdr_run.hpp"

namespace mfm::map {

struct PposOptions {
  pdr::FootInsOptions foot;            ///< foot INS parameters
  double still_s = 1.0;                ///< the foot at rest this long at the start (initial attitude)
  double min_stance_s = 0.04;          ///< shorter stance runs are not nodes
  double long_stance_s = 1.0;          ///< stance runs longer than this also get nodes at both ends
  double stride_sigma_m = 0.01;        ///< foot INS displacement between consecutive stances, per axis
  double stride_sigma_rel = 0.005;     ///< plus this fraction of the stride length
  double heading_walk_radprs = 3e-3;   ///< random walk of the heading correction [rad / sqrt(s)] (docs/map_building.md, tuning)
  double control_sigma_m = 0.3;        ///< a control point: the walker passes within this of the point
  double flag_sigmas = 3.0;            ///< flag a control point whose residual exceeds this many sigmas
  /// Lever arm from the foot at mid-stance to the phone in the walking frame (x forward, y left)
  /// [m]: prior mean and sigma; estimate_lever_arm = false holds it at the prior.
  Eigen::Vector2d lever_prior_m{0.3, 0.0};
  double lever_prior_sigma_m = 0.2;
  bool estimate_lever_arm = true;
  double phone_height_m = 1.3;         ///< z of the output positions (the map is horizontal)
  /// The phone's heading correction (smoothed walking direction minus the phone INS's device
  /// heading, at every phone epoch) is their circular mean within +-this of each output time [s].
  double heading_window_s = 5.0;
  double output_rate_hz = 50.0;        ///< rate of the phone poses (phone PDR epochs)
  int max_iterations = 100;
};

/// A control point (landmark) after the smoother.
struct PposControlPoint {
  double t_s = 0;
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();
  Eigen::Vector2d residual_m = Eigen::Vector2d::Zero();  ///< smoothed phone position - point
  bool flagged = false;                                  ///< |residual| > flag_sigmas * sigma
};

/// One smoother node (a stance epoch of the foot).
struct PposNode {
  double t_s = 0;
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();  ///< smoothed foot position
  double heading_correction_rad = 0;                ///< theta
  double walk_dir_rad = 0;                          ///< walking direction (ENU yaw) at the node
  double sigma_m = 0;                               ///< sqrt of the largest eigenvalue of its P_xy
  double heading_sigma_rad = 0;
};

struct PposResult {
  std::vector<io::PoseSample> poses;        ///< phone poses, strictly increasing times
  std::vector<double> sigma_m;              ///< per pose: horizontal position sigma [m]
  std::vector<double> heading_sigma_rad;    ///< per pose: heading sigma [rad]
  std::vector<PposNode> nodes;
  std::vector<PposControlPoint> control_points;
  Eigen::Vector2d lever_m = Eigen::Vector2d::Zero();  ///< estimated (or held) lever arm
  Eigen::Vector2d lever_sigma_m = Eigen::Vector2d::Zero();
  double toe_out_rad = 0;          ///< mean (stride direction - toe yaw): subtracted from the foot's yaw
  bool covariance_ok = false;      ///< sigmas computed (else they are NaN)
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  long flagged_control_points() const;
};

/// P-POS poses of `rec`. Needs the foot IMU and at least two control points (landmarks) whose
/// times lie within the foot track; throws std::runtime_error naming `recording_name` otherwise,
/// std::invalid_argument for bad options.
PposResult ppos_poses(const io::Recording& rec, const PposOptions& options, const std::string& recording_name);

}  // namespace mfm::map
