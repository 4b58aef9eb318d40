#pragma once
/// @file eval/map_diff.hpp
/// Comparison of two magnetic maps as in the paper's Table I (maps of one area built from different
/// phones), and of a map against the true field (simulation).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mfm/eval/stats.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/map/magnetic_map.hpp"

namespace mfm::eval {

/// Error statistics of the four components over a set of cells.
struct MapDiffStats {
  std::size_t cells = 0;
  ErrorStats north, east, up, magnitude;
};

/// Differences of map B against map A, B - A [uT], on their common cells: the valid cell centres
/// of A at which B's bilinear lookup (Eq. 20) is Ok. The grids may differ in origin, size and cell.
/// Components as in Table I: North, East, Vertical (up), and Magnitude |B_B| - |B_A|.
struct MapDiff {
  std::size_t reference_valid_cells = 0;  ///< valid cells of A
  std::size_t common_cells = 0;           ///< of those, where B's lookup is Ok

  ErrorStats north;      ///< of d_north_uT
  ErrorStats east;       ///< of d_east_uT
  ErrorStats up;         ///< of d_up_uT (Table I's "Vertical")
  ErrorStats magnitude;  ///< of d_magnitude_uT

  /// Per common cell, in A's storage order (row-major): its centre [m, x east, y north] and the
  /// differences B - A [uT], for CDFs (Fig. 11) and difference maps (Fig. 10).
  std::vector<Eigen::Vector2d> p_xy_m;
  std::vector<double> d_north_uT;
  std::vector<double> d_east_uT;
  std::vector<double> d_up_uT;
  std::vector<double> d_magnitude_uT;

  /// Per common cell: 1 if B's cell containing the point holds survey samples (measured), 0 if B's
  /// value there comes from the empty-cell interpolation (Eq. 6) only. Filled by the MagneticMap
  /// overloads (a bare view has no sample counts: then empty, and the two subsets below are empty).
  std::vector<std::uint8_t> b_measured;
  MapDiffStats measured;      ///< the common cells where B is measured
  MapDiffStats interpolated;  ///< the common cells where B is interpolated
};

/// Compares map B against map A (the grids are taken to be in the same ENU frame).
MapDiff compare_maps(const GridMapView<double>& a, const GridMapView<double>& b);

/// Compares map B against map A. Throws std::invalid_argument if they are of different floors, or
/// both are geo-referenced to different origins (their coordinates would not be comparable).
MapDiff compare_maps(const map::MagneticMap& a, const map::MagneticMap& b);

/// Errors of a map against the true field, map - truth: the true field sampled at the map's own
/// cell centres (sample_map_from_field) is A, the map is B; so the common cells are the map's valid
/// cells (where the true field is finite).
MapDiff compare_map_to_field(const map::MagneticMap& map, const map::FieldFunction& true_field_n_uT);

}  // namespace mfm::eval
