#include "mfm/eval/map_diff.hpp"

#include <stdexcept>
#include <string>

namespace mfm::eval {

namespace {
constexpr int kEast = 0, kNorth = 1, kUp = 2;  // field components of a cell (ENU)
MapDiffStats subset_stats(const MapDiff& d, std::uint8_t measured) {
  MapDiffStats s;
  std::vector<double> n, e, u, m;
  for (std::size_t i = 0; i < d.b_measured.size(); ++i) {
    if (d.b_measured[i] != measured) continue;
    n.push_back(d.d_north_uT[i]);
    e.push_back(d.d_east_uT[i]);
    u.push_back(d.d_up_uT[i]);
    m.push_back(d.d_magnitude_uT[i]);
  }
  s.cells = n.size();
  s.north = error_stats(n);
  s.east = error_stats(e);
  s.up = error_stats(u);
  s.magnitude = error_stats(m);
  return s;
}

}  // namespace

MapDiff compare_maps(const GridMapView<double>& a, const GridMapView<double>& b) {
  MapDiff d;
  const GridGeometry<double>& ga = a.geometry();
  for (int iy = 0; iy < ga.ny; ++iy) {
    for (int ix = 0; ix < ga.nx; ++ix) {
      if (!a.cell_valid(ix, iy)) continue;
      ++d.reference_valid_cells;
      const Eigen::Vector2d p = ga.cell_centre_m(ix, iy);
      Eigen::Vector3d B_b;
      if (b.lookup(p, &B_b) != MapLookupStatus::Ok) continue;
      const Eigen::Vector3d B_a = a.cell_field_n_uT(ix, iy);
      const Eigen::Vector3d diff = B_b - B_a;
      d.p_xy_m.push_back(p);
      d.d_north_uT.push_back(diff[kNorth]);
      d.d_east_uT.push_back(diff[kEast]);
      d.d_up_uT.push_back(diff[kUp]);
      d.d_magnitude_uT.push_back(B_b.norm() - B_a.norm());
    }
  }
  d.common_cells = d.p_xy_m.size();
  d.north = error_stats(d.d_north_uT);
  d.east = error_stats(d.d_east_uT);
  d.up = error_stats(d.d_up_uT);
  d.magnitude = error_stats(d.d_magnitude_uT);
  return d;
}

MapDiff compare_maps(const map::MagneticMap& a, const map::MagneticMap& b) {
  if (a.meta.floor != b.meta.floor)
    throw std::invalid_argument("compare_maps: maps of different floors (" + std::to_string(a.meta.floor) + " and " +
                                std::to_string(b.meta.floor) + ")");
  if (a.meta.origin && b.meta.origin && *a.meta.origin != *b.meta.origin)
    throw std::invalid_argument("compare_maps: maps in different local frames (different geodetic origins)");
  MapDiff d = compare_maps(a.view(), b.view());
  d.b_measured.reserve(d.p_xy_m.size());
  for (const Eigen::Vector2d& p : d.p_xy_m) {
    int ix = 0, iy = 0;
    const bool in = b.geometry().cell_of(p, &ix, &iy);
    d.b_measured.push_back(in && b.sample_count(ix, iy) > 0 ? 1 : 0);
  }
  d.measured = subset_stats(d, 1);
  d.interpolated = subset_stats(d, 0);
  return d;
}

MapDiff compare_map_to_field(const map::MagneticMap& map, const map::FieldFunction& true_field_n_uT) {
  map::MagneticMap truth = map::sample_map_from_field(map.geometry(), true_field_n_uT);
  truth.meta.floor = map.meta.floor;
  truth.meta.origin = map.meta.origin;
  return compare_maps(truth, map);
}

}  // namespace mfm::eval
