#pragma once
/// @file map/pose_interpolator.hpp
/// A pose stream read at arbitrary times (the magnetometer's, a Wi-Fi scan's). Its own file, apart
/// from survey_poses.hpp, so that a user of the interpolation (the fingerprints, which mfm_locate
/// links) does not pull in the pose sources and their Ceres problems.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "mfm/io/recording.hpp"

namespace mfm::map {

/// Interpolation of a pose stream at arbitrary times: position linearly, attitude by slerp
/// (shortest arc) between the two poses around t.
class PoseInterpolator {
 public:
  enum class Status {
    kOk,           ///< pose written
    kOutsideSpan,  ///< t before the first or after the last pose (or not finite)
    kInGap,        ///< the two poses around t are more than max_gap_s apart
  };

  /// `poses` must outlive the interpolator. Throws std::invalid_argument if there are fewer than
  /// two poses, a time does not increase strictly, a value is not finite, or max_gap_s is not > 0.
  PoseInterpolator(const std::vector<io::PoseSample>& poses, double max_gap_s);

  /// The pose at t_s. A time equal to a pose's time returns that pose, whatever the gaps around it.
  Status at(double t_s, Eigen::Vector3d* p_n_m, Eigen::Quaterniond* q_b_n) const;

  double t_begin_s() const { return poses_.front().t_s; }
  double t_end_s() const { return poses_.back().t_s; }

 private:
  const std::vector<io::PoseSample>& poses_;
  double max_gap_s_;
};

}  // namespace mfm::map
