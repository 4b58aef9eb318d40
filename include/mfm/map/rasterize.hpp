#pragma once
/// @file map/rasterize.hpp
/// From survey samples to a grid map (paper Section IV-C): the field of each magnetometer sample
/// in n (Eq. 5 with the survey poses), averaged per cell (Eq. 7), and empty cells filled by the
/// inverse-distance interpolation of Eq. 6.
///
/// Frames: positions x east, y north [m]; fields east, north, up [uT] (ENU), as mfm::GridGeometry
/// and the map file (docs/formats.md).

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "mfm/io/field_samples.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"

namespace mfm::map {

/// Eq. 5 along a survey: for each magnetometer sample m_b (raw, body frame), the pose at its time
/// (mfm::map::PoseInterpolator: position linear, attitude slerp) gives B_n = C_b_n (m_b - bias_b_uT)
/// at the pose's horizontal position (its height is dropped: one map per floor). Samples outside the
/// poses' time span or inside a gap between poses longer than max_pose_gap_s are skipped and
/// counted. The magnetometer stream need not be sorted; output keeps its order.
/// Throws std::invalid_argument for fewer than two poses, pose times not strictly increasing,
/// non-finite poses, magnetometer samples or bias, or max_pose_gap_s not > 0.
/// If C_b_n is not null it receives, per field sample (same order), the attitude used (body to n).
io::FieldSamples field_samples_from_poses(const std::vector<io::PoseSample>& poses,
                                          const std::vector<io::Vec3Sample>& mag_b_uT,
                                          const Eigen::Vector3d& bias_b_uT, double max_pose_gap_s,
                                          std::vector<Eigen::Matrix3d>* C_b_n = nullptr);

/// How samples become a grid.
struct RasterOptions {
  double cell_m = 0.3;                  ///< side of a cell [m] (the paper's 0.3 m), > 0
  double interpolation_radius_m = 1.0;  ///< Eq. 6 search radius [m] (the paper's 1 m); 0: no interpolation
  int floor = 0;                        ///< written to meta.floor
  /// A point that is a cell centre of every grid this options object produces: cell centres lie on
  /// the lattice grid_anchor_m + cell_m * (i, j), i, j integers. With the default (the local frame's
  /// origin), maps of the same floor and cell size built from different surveys share their cell
  /// centres, so compare_maps() compares cell against cell without re-interpolating.
  Eigen::Vector2d grid_anchor_m = Eigen::Vector2d::Zero();
};

/// Counts of a rasterised map.
struct RasterStats {
  int measured_cells = 0;      ///< cells holding at least one sample
  int interpolated_cells = 0;  ///< cells filled by Eq. 6
  int total_cells = 0;         ///< nx * ny
};

/// Rasterises samples into a map.
///
/// Grid: the smallest rectangle of lattice cells (see RasterOptions::grid_anchor_m) that contains
/// every sample. A sample at p belongs to the lattice cell whose centre is nearest along each axis,
/// i = floor((x - anchor_x) / cell_m + 1/2) (a point on a shared edge goes to the east / north
/// cell, as GridGeometry::cell_of). So x0_m = anchor_x + cell_m * min_i, nx = max_i - min_i + 1,
/// likewise in y; the rectangle is at most one cell wider than the samples' bounding box in each
/// direction, and the outermost samples lie in the outermost cells.
///
/// Cells: each cell with samples gets the mean of their fields (component by component), their
/// count and their spread, the RMS of |B_i - B_mean| (MagneticMap::set_cell). Then, if
/// interpolation_radius_m > 0, interpolate_empty_cells(). Metadata: floor and
/// creation.interpolation_radius_m are set; origin, building, biases and provenance are left for
/// the caller.
///
/// Throws std::invalid_argument for no samples, a non-finite sample, cell_m not > 0 or not
/// finite, a negative or non-finite radius, a non-finite anchor, or a grid of more than
/// kMaxRasterCells cells.
MagneticMap rasterize(const std::vector<io::FieldSample>& samples, const RasterOptions& options,
                      RasterStats* stats = nullptr);

/// Largest grid rasterize() makes (25 million cells: a 1.5 km x 1.5 km floor at 0.3 m).
inline constexpr long long kMaxRasterCells = 25'000'000;

/// Eq. 6: fills the map's invalid cells by inverse-distance interpolation between measured cells.
///
/// For an invalid cell c0 the 8 directions (E, W, N, S, NE, SW, NW, SE) are taken as 4 opposite
/// pairs, the 4 lines through c0: E-W, N-S, NE-SW, NW-SE. Along each direction the cells
/// c0 + k * (dx, dy), k = 1, 2, ..., are searched for the nearest one that is valid in the map as it
/// was before this call ("measured": a cell filled in this pass never feeds another), at most
/// radius_m away (centre to centre, d = k * cell_m * |(dx, dy)|, so k * cell_m * sqrt(2) on the
/// diagonals; a distance equal to the radius within rounding counts as inside). When both
/// directions of a pair find a cell, i at d_i and j at d_j, the pair gives
///   M_ij = (d_i M_j + d_j M_i) / (d_i + d_j)
/// (each end weighted by the other's distance: linear interpolation along the line). c0 becomes the
/// mean of M_ij over the pairs found, with sample count 0; with no pair it stays invalid.
/// Sets meta.creation.interpolation_radius_m = radius_m. Returns the number of cells filled.
/// Throws std::invalid_argument if radius_m is negative or not finite (0 fills nothing).
int interpolate_empty_cells(MagneticMap& map, double radius_m);

}  // namespace mfm::map
