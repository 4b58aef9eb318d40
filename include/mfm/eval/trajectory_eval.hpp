#pragma once
/// @file eval/trajectory_eval.hpp
/// Position errors of an estimated trajectory against ground truth (simulation) or landmarks
/// (real logs), as in the paper's Table III and Fig. 13.

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/io/track_files.hpp"

namespace mfm::eval {

using io::Trajectory;  // io/track_files.hpp: the trajectory file's type, its reader and writer

/// Position at time t by linear interpolation; false outside [t_first, t_last].
bool position_at(const Trajectory& traj, double t_s, Eigen::Vector2d* p_n_m);

/// Horizontal errors |p_est(t) - p_ref| at reference points inside the trajectory's time span.
struct PositionErrors {
  std::vector<double> t_s;
  std::vector<double> error_m;
  std::size_t reference_points = 0;  ///< how many there were, including those outside the span
};

/// Against dense truth (simulation): at every truth epoch from `t_start_s` on.
PositionErrors errors_vs_truth(const Trajectory& est, const std::vector<io::PoseSample>& truth, double t_start_s = -1e300);

/// Against landmarks (real logs): at every landmark time.
PositionErrors errors_vs_landmarks(const Trajectory& est, const std::vector<io::Landmark>& landmarks);

/// Errors against the recording's `reference`: "truth" (simulation), "landmarks" (real logs) or
/// "auto" (truth if the recording has it, else landmarks); `used` (may be null) gets the one used.
/// Throws std::invalid_argument for another name, std::runtime_error naming `rec_label` when the
/// reference is not in the recording, or `traj_label` when no reference point lies in its span.
/// What `mfm_eval traj` and the Python package score.
PositionErrors errors_vs_reference(const Trajectory& est, const io::Recording& rec, const std::string& reference,
                                   double t_start_s, const std::string& rec_label, const std::string& traj_label,
                                   std::string* used = nullptr);

/// The truth of a recording as a horizontal trajectory (for pictures).
Trajectory trajectory_of(const std::vector<io::PoseSample>& poses);

}  // namespace mfm::eval
