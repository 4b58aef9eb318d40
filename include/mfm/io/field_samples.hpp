#pragma once
/// @file io/field_samples.hpp
/// Field samples: the magnetic field in the navigation frame at horizontal positions, what a
/// survey yields (map/rasterize.hpp's field_samples_from_poses) and what a data set may hold
/// directly (io/aalto.hpp). They are the input of the grid map (map/rasterize.hpp).
///
/// Frames: positions x east, y north [m]; fields east, north, up [uT] (ENU), as mfm::GridGeometry
/// and the map file (docs/formats.md).

#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace mfm::io {

/// One field sample in the navigation frame at a horizontal position.
struct FieldSample {
  double t_s = 0;
  Eigen::Vector2d p_xy_m = Eigen::Vector2d::Zero();   ///< x east, y north [m]
  Eigen::Vector3d B_n_uT = Eigen::Vector3d::Zero();   ///< east, north, up [uT]
  /// Which recording (survey walk, robot sequence) the sample is from: samples of one source share
  /// its errors (attitude, calibration), those of different sources do not (map/field_gp.hpp).
  int source = 0;
};

/// Field samples of one recording and what was left out.
struct FieldSamples {
  std::vector<FieldSample> samples;
  std::size_t skipped_outside_span = 0;  ///< magnetometer samples before the first / after the last pose
  std::size_t skipped_in_gap = 0;        ///< magnetometer samples inside a pose gap > max_pose_gap_s
  std::size_t skipped() const { return skipped_outside_span + skipped_in_gap; }
};

}  // namespace mfm::io
