#include "mfm/plot/map_figures.hpp"

#include <cmath>
#include <limits>

#include "mfm/plot/figures.hpp"

namespace mfm::plot {

namespace {

Grid empty_grid(const GridGeometry<double>& g) {
  Grid out;
  out.x0_m = g.x0_m;
  out.y0_m = g.y0_m;
  out.cell_m = g.cell_m;
  out.nx = g.nx;
  out.ny = g.ny;
  out.values.assign(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny),
                    std::numeric_limits<double>::quiet_NaN());
  return out;
}

}  // namespace

void save_map_png(const map::MagneticMap& m, const std::string& title, const std::filesystem::path& png) {
  const auto& g = m.geometry();
  Grid north = empty_grid(g), east = north, up = north, mag = north, sd = north;
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      if (!m.valid(ix, iy)) continue;
      const Eigen::Vector3d B = m.field_n_uT(ix, iy);
      const std::size_t i = static_cast<std::size_t>(g.linear_index(ix, iy));
      east.values[i] = B.x();
      north.values[i] = B.y();
      up.values[i] = B.z();
      mag.values[i] = B.norm();
      if (const auto s = m.field_sd_uT(ix, iy)) sd.values[i] = *s;
    }
  std::vector<HeatmapPanel> panels = {
      {"North", "uT", north}, {"East", "uT", east}, {"Vertical (up)", "uT", up}, {"Magnitude", "uT", mag}};
  // A field model's predictive standard deviation (mfm_map build --field gp), beside the field.
  if (m.has_field_sd()) panels.push_back({"Predictive sd", "uT", sd});
  save_heatmaps(panels, title, false, png);
}

void save_map_diff_png(const eval::MapDiff& d, const GridGeometry<double>& g, const std::string& title,
                       const std::filesystem::path& png) {
  Grid north = empty_grid(g), east = north, up = north, mag = north;
  for (std::size_t k = 0; k < d.p_xy_m.size(); ++k) {
    int ix = 0, iy = 0;
    if (!g.cell_of(d.p_xy_m[k], &ix, &iy)) continue;
    const std::size_t i = static_cast<std::size_t>(g.linear_index(ix, iy));
    north.values[i] = d.d_north_uT[k];
    east.values[i] = d.d_east_uT[k];
    up.values[i] = d.d_up_uT[k];
    mag.values[i] = d.d_magnitude_uT[k];
  }
  save_heatmaps({{"North diff", "uT", north}, {"East diff", "uT", east}, {"Vertical diff", "uT", up},
                 {"Magnitude diff", "uT", mag}},
                title, true, png);
}

}  // namespace mfm::plot
