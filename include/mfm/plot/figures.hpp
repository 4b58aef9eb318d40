#pragma once
/// @file plot/figures.hpp
/// High-level PNG figures for mfm_eval: magnetic map heatmaps (paper Fig. 9), trajectories over
/// truth or landmarks (Fig. 12) and error CDFs (Fig. 13). Each has axes with ticks at round steps,
/// numeric tick labels, axis labels, a title and (for line plots) a legend. Files are written
/// atomically.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "mfm/plot/canvas.hpp"  // Rgb, Canvas

namespace mfm::plot {

/// A regular grid of values over the ENU plane: cell (ix, iy) is centred at
/// (x0_m + ix*cell_m, y0_m + iy*cell_m), values row-major values[iy*nx + ix]; NaN marks an invalid
/// (empty) cell.
struct Grid {
  double x0_m = 0, y0_m = 0, cell_m = 1;
  int nx = 0, ny = 0;
  std::vector<double> values;
};

/// One heatmap: a title (e.g. "north"), the unit of the values (e.g. "uT") and the grid.
struct HeatmapPanel {
  std::string title;
  std::string unit;
  Grid grid;
};

/// Draws the panels side by side (1 to 3 panels), 2x2 for four (Fig. 9: north, east, vertical,
/// magnitude), or in a near-square arrangement for more. Each panel has its own colour scale from
/// the 0.5 % to the 99.5 % quantile of its valid cells (values beyond saturate): viridis, or, when `diverging`, a blue-white-red
/// map symmetric about zero (white = 0; for differences). A colour bar is labelled with values and
/// the unit; invalid cells are light grey; axes are in metres (x east, y north, equal aspect). A
/// constant grid gets a small range around its value; an all-NaN grid an empty panel saying
/// "no valid cells". Throws std::invalid_argument if there are no panels or a grid is malformed
/// (nx or ny not positive, values.size() != nx*ny, cell_m not positive, x0_m/y0_m not finite),
/// std::runtime_error if the file cannot be written.
void save_heatmaps(const std::vector<HeatmapPanel>& panels, const std::string& title, bool diverging,
                   const std::filesystem::path& png);

/// One plotted data series; `x` and `y` have the same length. A NaN in x or y breaks the line.
struct Series {
  std::string label;  ///< legend entry; series with an empty label are not listed
  std::vector<double> x, y;
  Rgb color;
  bool line = true;     ///< join consecutive points
  bool markers = false;  ///< a dot at each point (also drawn when `line` is false)
};

/// Figure options for save_xy_plot. `equal_aspect`: one metre is as long along x as along y.
struct XyPlotOptions {
  std::string title, xlabel, ylabel;
  bool equal_aspect = false;
  int width = 1000, height = 700;  ///< image size in pixels, at least 300 x 200
};

/// Line/marker plot: trajectories over truth or landmarks (Fig. 12, equal_aspect = true), error
/// CDFs (Fig. 13). The axes cover all finite points with a small margin; the legend goes in the
/// corner with the fewest points. Series without finite points are listed but draw nothing.
/// Throws std::invalid_argument if a series' x and y lengths differ or the size is too small,
/// std::runtime_error if the file cannot be written.
void save_xy_plot(const std::vector<Series>& series, const XyPlotOptions& options,
                  const std::filesystem::path& png);

/// A distinct colour for series i (a fixed qualitative palette of 10, Tableau 10; repeats after).
Rgb palette(std::size_t i);

/// Colour of `t` in [0, 1] (clamped; NaN gives light grey) on viridis, or on the blue-white-red
/// diverging map when `diverging` (t = 0.5 is white).
Rgb colormap(double t, bool diverging);

/// Tick positions at a round step (1, 2 or 5 times a power of ten) inside [lo, hi], at most about
/// `max_ticks` of them (at least 2 when the range allows). Empty if lo or hi is not finite;
/// {lo} if lo == hi.
std::vector<double> nice_ticks(double lo, double hi, int max_ticks);

}  // namespace mfm::plot
