#pragma once
/// @file sim/floor.hpp
/// The simulated floor: an office floor with a corridor and rooms, and the physical sources of its
/// magnetic anomalies.

#include <Eigen/Core>
#include <vector>

#include "mfm/sim/field_model.hpp"
#include "mfm/sim/rng.hpp"

namespace mfm::sim {

struct Rect {
  double x0_m = 0, y0_m = 0, x1_m = 0, y1_m = 0;
  double width() const { return x1_m - x0_m; }
  double depth() const { return y1_m - y0_m; }
  Eigen::Vector2d centre() const { return {0.5 * (x0_m + x1_m), 0.5 * (y0_m + y1_m)}; }
  bool contains(const Eigen::Vector2d& p, double margin = 0) const {
    return p.x() >= x0_m + margin && p.x() <= x1_m - margin && p.y() >= y0_m + margin && p.y() <= y1_m - margin;
  }
};

struct Room {
  Rect area;
  Eigen::Vector2d door_m;  ///< centre of the door in the corridor wall
  bool north = false;      ///< north of the corridor (door in its south wall)
};

/// Floor plan in the local ENU frame: x east along the corridor, y north; origin at the floor's
/// south-west corner.
struct FloorPlan {
  Rect outline;
  Rect corridor;
  std::vector<Room> rooms;
};

/// The default floor, after the paper's test floor: 94 m x 22 m, a 2.5 m corridor along x in the
/// middle, 8 rooms on each side (11.75 m x 9.75 m) with a 1 m door onto the corridor.
FloorPlan default_floor();

/// How densely and strongly the building is magnetised. The defaults were chosen so that the
/// field statistics along walks resemble those of the real IPIN logs (docs/results.md).
struct AnomalyParams {
  double slab_spacing_m = 1.1;         ///< rebar "hot spots" in the floor slab, jittered grid
  double slab_depth_m = 0.10;          ///< below the floor surface
  double slab_moment_Am2 = 12.0;       ///< log-normal median of a slab dipole's moment
  double slab_log_sigma = 0.7;
  double ceiling_height_m = 3.0;       ///< the slab above
  double ceiling_moment_Am2 = 35.0;
  double deep_spacing_m = 5.0;         ///< large steel parts of the storey below (beams, machinery)
  double deep_depth_m = 3.5;
  double deep_moment_Am2 = 3000.0;
  double column_spacing_m = 7.8;       ///< steel columns along both corridor walls
  double column_moment_Am2 = 8.0;      ///< per 0.3 m of column
  int radiators_per_room = 1;          ///< under the outer window
  double radiator_moment_Am2 = 15.0;   ///< per 0.25 m of radiator
};

/// Draws the dipoles of a floor (deterministic for a given generator state).
std::vector<Dipole> draw_anomalies(const FloorPlan& floor, const AnomalyParams& params,
                                   const Eigen::Vector3d& earth_n_uT, Rng& rng);

}  // namespace mfm::sim
