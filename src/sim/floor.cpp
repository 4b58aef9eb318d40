#include "mfm/sim/floor.hpp"

#include <cmath>

namespace mfm::sim {

FloorPlan default_floor() {
  FloorPlan f;
  f.outline = {0.0, 0.0, 94.0, 22.0};
  f.corridor = {0.0, 9.75, 94.0, 12.25};
  const int per_side = 8;
  const double w = 94.0 / per_side;
  for (int side = 0; side < 2; ++side)
    for (int i = 0; i < per_side; ++i) {
      Room r;
      r.north = side == 1;
      r.area = r.north ? Rect{i * w, 12.25, (i + 1) * w, 22.0} : Rect{i * w, 0.0, (i + 1) * w, 9.75};
      r.door_m = {r.area.centre().x(), r.north ? 12.25 : 9.75};
      f.rooms.push_back(r);
    }
  return f;
}

namespace {

// A moment mostly along the Earth's field (induced magnetisation) plus a random remanent part.
Eigen::Vector3d random_moment(double median, double log_sigma, const Eigen::Vector3d& earth_dir, Rng& rng) {
  const double mag = median * std::exp(log_sigma * rng.normal());
  const Eigen::Vector3d remanent = rng.normal3();
  const Eigen::Vector3d dir = (0.6 * earth_dir + 0.8 * remanent.normalized()).normalized();
  return mag * dir;
}

}  // namespace

std::vector<Dipole> draw_anomalies(const FloorPlan& floor, const AnomalyParams& p, const Eigen::Vector3d& earth,
                                   Rng& rng) {
  std::vector<Dipole> out;
  const Eigen::Vector3d edir = earth.normalized();
  const Rect& o = floor.outline;
  // Floor slab and ceiling slab: jittered grids slightly beyond the outline.
  for (int layer = 0; layer < 2; ++layer) {
    const double z = layer == 0 ? -p.slab_depth_m : p.ceiling_height_m + p.slab_depth_m;
    const double median = layer == 0 ? p.slab_moment_Am2 : p.ceiling_moment_Am2;
    for (double y = o.y0_m - 2.0; y <= o.y1_m + 2.0; y += p.slab_spacing_m)
      for (double x = o.x0_m - 2.0; x <= o.x1_m + 2.0; x += p.slab_spacing_m) {
        // Each draw in its own declarator, in a fixed order: the order in which a call's arguments
        // (or an operator's operands) are evaluated is the compiler's choice, and the world of a
        // seed was GCC's (y first) but another under clang. The same holds below and in scenario.cpp.
        const double dy = rng.uniform(-0.45, 0.45), dx = rng.uniform(-0.45, 0.45);
        const Eigen::Vector3d pos(x + dx * p.slab_spacing_m, y + dy * p.slab_spacing_m, z);
        out.push_back({pos, random_moment(median, p.slab_log_sigma, edir, rng)});
      }
  }
  // The storey below: sparse, strong, deep sources that vary the field over several metres.
  for (double y = o.y0_m - 4.0; y <= o.y1_m + 4.0; y += p.deep_spacing_m)
    for (double x = o.x0_m - 4.0; x <= o.x1_m + 4.0; x += p.deep_spacing_m) {
      const double dy = rng.uniform(-0.4, 0.4), dx = rng.uniform(-0.4, 0.4);
      const Eigen::Vector3d pos(x + dx * p.deep_spacing_m, y + dy * p.deep_spacing_m, -p.deep_depth_m);
      out.push_back({pos, random_moment(p.deep_moment_Am2, 0.6, edir, rng)});
    }
  // Steel columns in both corridor walls: chains of dipoles from floor to ceiling.
  for (double wall_y : {floor.corridor.y0_m - 0.35, floor.corridor.y1_m + 0.35})
    for (double x = o.x0_m + 0.5 * p.column_spacing_m; x < o.x1_m; x += p.column_spacing_m) {
      bool at_door = false;  // no column in a doorway
      for (const Room& r : floor.rooms) at_door = at_door || std::abs(r.door_m.x() - x) < 1.5;
      if (at_door) continue;
      const Eigen::Vector3d m = random_moment(p.column_moment_Am2, 0.3, Eigen::Vector3d::UnitZ(), rng);
      for (double z = 0.15; z < p.ceiling_height_m; z += 0.3) out.push_back({{x, wall_y, z}, m});
    }
  // Radiators under the outer windows: horizontal chains at 0.5 m.
  for (const Room& r : floor.rooms)
    for (int k = 0; k < p.radiators_per_room; ++k) {
      const double y = r.north ? r.area.y1_m - 0.15 : r.area.y0_m + 0.15;
      const double xc = r.area.x0_m + rng.uniform(0.3, 0.7) * r.area.width();
      const Eigen::Vector3d m = random_moment(p.radiator_moment_Am2, 0.3, edir, rng);
      for (double x = xc - 0.75; x <= xc + 0.75; x += 0.25) out.push_back({{x, y, 0.5}, m});
    }
  return out;
}

}  // namespace mfm::sim
