#pragma once
/// @file plot/map_figures.hpp
/// Pictures of magnetic maps: the four components (the paper's Fig. 9) and map differences (Fig. 10).

#include <filesystem>
#include <string>

#include "mfm/eval/map_diff.hpp"
#include "mfm/map/magnetic_map.hpp"

namespace mfm::plot {

/// North, east, vertical (up) and magnitude of a map's valid cells as four heat maps [uT], and a
/// fifth of the predictive standard deviation when the map has one (--field gp); invalid cells grey.
void save_map_png(const map::MagneticMap& map, const std::string& title, const std::filesystem::path& png);

/// The differences of a comparison (B - A) on the reference map's grid, four panels on
/// zero-centred diverging scales; cells without a common value grey.
void save_map_diff_png(const eval::MapDiff& diff, const GridGeometry<double>& reference_grid,
                       const std::string& title, const std::filesystem::path& png);

}  // namespace mfm::plot
