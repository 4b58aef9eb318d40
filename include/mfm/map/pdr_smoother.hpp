#pragma once
/// @file map/pdr_smoother.hpp
/// The "phone walking survey" pose source: the phone's own PDR (pdr/pdr_run.hpp) held to the
/// walk's landmarks (control points passed at a recorded time) by a batch least-squares smoother
/// (Ceres). docs/map_building.md, "survey poses".
///
/// Model (one node per PDR epoch, or every `decimation`-th):
/// - unknowns per node k: position x_k (east, north) [m] and a correction c_k = (dpsi_k, ds_k) of
///   the PDR: heading offset [rad] and step-scale offset [-], slowly varying;
/// - PDR factor k -> k+1:  x_{k+1} - x_k = (1 + ds_k) R(dpsi_k) (p_{k+1} - p_k)  (p: PDR positions),
///   sigma = pdr_sigma_m_per_sqrt_s * sqrt(dt) per axis;
/// - random walk c_{k+1} - c_k with sigmas heading_rw / scale_rw * sqrt(dt); a weak prior on c_0;
/// - landmark factor: (1 - w) x_a + w x_b = landmark, the two nodes a, b around the landmark's
///   time, sigma = landmark_sigma_m per axis, robust: a first solve with a Huber loss (scale
///   landmark_huber, in sigmas), then a second from there with a Cauchy loss (scale 2 landmark_huber),
///   so a wrong landmark stops pulling and is left with a large residual (flagged) instead of being
///   followed.
/// Initial values: per landmark segment, the PDR between two consecutive landmarks turned and scaled
/// onto them (closure error spread over the segment); where a segment is too short to tell (< 2 m),
/// the previous segment's correction, starting from a similarity fit of the whole track.
/// Output attitude: the PDR's C_b_n turned about the vertical by dpsi_k; heading = PDR heading + dpsi.
/// Sigmas: ceres::Covariance (the linearised posterior at the solution, Huber weights included) of
/// the position and correction blocks; heading sigma = sigma of dpsi_k (the PDR's own short-term
/// heading noise about the corrected heading is not in the model).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/pdr/pdr_run.hpp"

namespace mfm::map {

struct PdrSmootherOptions {
  std::size_t decimation = 1;             ///< a node every this many PDR epochs (>= 1)
  double pdr_sigma_m_per_sqrt_s = 0.2;    ///< PDR displacement noise (0.063 m per 0.1 s) [m/sqrt(s)]
  double heading_rw_rad_per_sqrt_s = 0.05;  ///< random walk of the heading correction [rad/sqrt(s)]
  double scale_rw_per_sqrt_s = 0.02;      ///< random walk of the step-scale correction [1/sqrt(s)]
  double heading_prior_sigma_rad = 0.6;   ///< prior on dpsi_0 about the initial fit [rad]
  double scale_prior_sigma = 0.3;         ///< prior on ds_0 about the initial fit
  double landmark_sigma_m = 0.3;          ///< landmark position sigma per axis (button timing, offset) [m]
  double landmark_huber = 1.0;            ///< Huber scale of the landmark factor, in sigmas
  double flag_sigmas = 3.0;               ///< flagged: residual norm after the solve > this * landmark_sigma_m
  /// Landmark times up to this far outside the track's span are moved onto its ends [s]; further out
  /// is an error.
  double landmark_time_tolerance_s = 0.5;
  bool compute_covariance = true;         ///< false: sigmas are NaN (saves the covariance time)
  int max_iterations = 100;
};

/// One smoothed epoch (at a node).
struct SmoothedEpoch {
  double t_s = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();  ///< x, y smoothed; z the PDR's
  double heading_rad = 0;                            ///< PDR heading + dpsi (ENU yaw)
  Eigen::Quaterniond q_b_n = Eigen::Quaterniond::Identity();  ///< Rz(dpsi) * PDR C_b_n
  double dpsi_rad = 0;                               ///< heading correction
  double ds = 0;                                     ///< step-scale correction (scale 1 + ds)
  Eigen::Matrix2d P_xy_m2 = Eigen::Matrix2d::Constant(std::numeric_limits<double>::quiet_NaN());
  double sigma_m = std::numeric_limits<double>::quiet_NaN();  ///< sqrt of the largest eigenvalue of P_xy
  double heading_sigma_rad = std::numeric_limits<double>::quiet_NaN();  ///< sigma of dpsi
};

/// A landmark after the solve.
struct LandmarkFit {
  std::size_t index = 0;  ///< in the landmark list given
  double t_s = 0;
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();    ///< the landmark
  Eigen::Vector2d residual_m = Eigen::Vector2d::Zero();  ///< smoothed position at t_s - landmark
  bool flagged = false;   ///< residual beyond flag_sigmas: "could not reconcile"
};

struct SmoothedTrack {
  std::vector<SmoothedEpoch> epochs;
  std::vector<LandmarkFit> landmarks;
  std::vector<std::size_t> flagged;      ///< indices (into the landmark list) of flagged landmarks
  double rms_residual_m = 0;             ///< RMS of the landmark residual norms, all landmarks
  double rms_residual_unflagged_m = 0;   ///< the same over the landmarks not flagged
  double initial_heading_rad = 0, initial_scale = 1;  ///< the similarity fit used as initial values
  int iterations = 0;
  bool converged = false;
  bool covariance_ok = false;            ///< false: the sigmas are NaN
  double solve_s = 0, covariance_s = 0;  ///< wall time [s]
};

/// Smooths `track` (the PDR run from the first landmark) with `landmarks` (time-ordered or not).
/// Throws std::invalid_argument: fewer than 2 landmarks, fewer than 2 nodes, a landmark time outside
/// the track (beyond the tolerance), a non-finite value, bad options.
SmoothedTrack smooth_pdr(const pdr::PdrTrack& track, const std::vector<io::Landmark>& landmarks,
                         const PdrSmootherOptions& options = {});

/// The PDR of `rec` from its first landmark (start_time = landmarks[0].t_s, start_xy = its position,
/// heading from the phone unless `pdr_options` gives one; `pdr_options`' start fields are replaced),
/// then smooth_pdr(). Throws std::invalid_argument (fewer than 2 landmarks, PDR failures).
SmoothedTrack smooth_recording(const io::Recording& rec, const PdrSmootherOptions& options = {},
                               pdr::PdrRunOptions pdr_options = {});

/// The smoothed epochs as survey poses (t, p_n_m, q_b_n).
std::vector<io::PoseSample> smoothed_poses(const SmoothedTrack& track);

}  // namespace mfm::map
