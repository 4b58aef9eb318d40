// The particle filter of the start (particle_filter.hpp) on profile points made directly from the
// synthetic field (matcher_test_world.hpp): a walk whose PDR frame is turned 50 deg and whose steps
// are 5 % short, seen through a magnetometer with a constant body-frame offset. From anywhere on
// the map and any turn the particles converge onto the true position and turn, and the offset
// changes nothing of that (bias-free); on a flat field nothing converges; particles leaving the
// valid cells lose their weight; bad parameters and starts are refused.

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "core/matcher_test_world.hpp"
#include "core/scalars.hpp"
#include "mfm/particle_filter.hpp"

namespace {

template <class T>
class ParticleFilter : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(ParticleFilter, Scalars);

template <class T>
using Filter = mfm::MagParticleFilter<T, 8192>;

/// A profile point every 0.3 m along a closed walk (a rounded rectangle inside the map): its
/// odometry displacement (the truth turned by -turn and shrunk by 1 / scale), the PDR attitude in
/// the odometry frame, and the raw field with `offset_b` added.
struct ProfileWalk {
  double turn = 50 * kDeg;   // odometry frame -> navigation frame
  double scale = 1.05;       // true step / PDR step
  Vec3d offset_b{0, 0, 0};
  double pitch = 40 * kDeg;
  std::vector<Vec2d> p;      // true positions
  std::vector<double> yaw;   // true walking direction
  ProfileWalk() {
    // A 16 x 10 m loop from (7, 8), counter-clockwise, twice.
    const Vec2d corners[4] = {{7, 8}, {23, 8}, {23, 18}, {7, 18}};
    for (int lap = 0; lap < 2; ++lap)
      for (int k = 0; k < 4; ++k) {
        const Vec2d a = corners[k], b = corners[(k + 1) % 4];
        const int n = static_cast<int>((b - a).norm() / 0.3);
        for (int i = 0; i < n; ++i) {
          p.push_back(a + (b - a) * (double(i) / n));
          yaw.push_back(std::atan2(b.y() - a.y(), b.x() - a.x()) - 0.5 * kPiD);  // device y axis along the walk
        }
      }
  }
  /// From point `from` on, the truth is moved by `jump` [m] that the PDR never saw (a kidnap).
  Vec2d jump{0, 0};
  std::size_t jump_from = SIZE_MAX;
  Vec2d truth(std::size_t i) const { return i >= jump_from ? Vec2d(p[i] + jump) : p[i]; }
  template <class T>
  void feed(Filter<T>& f, std::size_t from, std::size_t to, bool flat = false) const {
    for (std::size_t i = from; i < to && i < p.size(); ++i) {
      const Vec2d d = i == 0 ? Vec2d::Zero() : Vec2d(p[i] - p[i - 1]);
      const Vec2d dq = rot2(-turn) * d / scale;
      const Mat3d C_true = rot_z(yaw[i]) * rot_x(pitch);
      const Mat3d C_odo = rot_z(-turn) * C_true;
      const Vec2d x = truth(i);
      const Vec3d B = flat ? Vec3d(5.0, 20.0, -40.0) : synthetic_field(x.x(), x.y());
      const Vec3d m = C_true.transpose() * B + offset_b;
      f.update(dq.cast<T>(), C_odo.cast<T>(), m.cast<T>());
    }
  }
};

template <class T>
mfm::ParticleParams<T> params() {
  mfm::ParticleParams<T> pp;
  pp.particles = 8192;
  return pp;
}

/// The whole map as the start: its centre, its half-diagonal as sigma (k_sigma covers every cell).
template <class T>
std::unique_ptr<Filter<T>> anywhere(const TestMap<T>& map, const mfm::ParticleParams<T>& pp) {
  const auto& g = map.g;
  const mfm::Vec2<T> lo(g.x0_m, g.y0_m), hi = lo + g.cell_m * mfm::Vec2<T>(T(g.nx - 1), T(g.ny - 1));
  return std::make_unique<Filter<T>>(pp, map.view(), mfm::Vec2<T>(T(0.5) * (lo + hi)), T(0.5) * (hi - lo).norm(), mfm::kPi<T>);
}

TYPED_TEST(ParticleFilter, ConvergesOntoThePlaceAndTurnFromAnywhere) {
  using T = TypeParam;
  const TestMap<T> map;
  for (const Vec3d& offset : {Vec3d(0, 0, 0), Vec3d(30, -25, 18)}) {
    ProfileWalk w;
    w.offset_b = offset;
    auto f = anywhere(map, params<T>());
    ASSERT_TRUE(f->is_valid()) << f->invalid_reason();
    EXPECT_EQ(f->size(), 8192);
    EXPECT_EQ(f->cells(), long(map.g.cell_count()));
    EXPECT_FALSE(f->estimate().converged);
    EXPECT_GT(f->estimate().turn_sigma_rad, 1.5);  // the whole circle
    const std::size_t n = w.p.size() / 2;          // one lap (52 m)
    std::size_t converged_at = 0;
    for (std::size_t i = 0; i < n; ++i) {
      w.feed(*f, i, i + 1);
      if (!converged_at && f->estimate().converged) converged_at = i;
    }
    ASSERT_GT(converged_at, 0u) << "offset " << offset.transpose();
    EXPECT_GE(double(converged_at) * 0.3, 15.0 - 0.6);  // min_walk_m (the odometry's length, 5 % short)
    const auto& e = f->estimate();
    EXPECT_TRUE(e.converged);
    EXPECT_LT((e.p_xy_m.template cast<double>() - w.p[n - 1]).norm(), 0.6) << "offset " << offset.transpose();
    EXPECT_LT(std::abs(mfm::wrap_pi(double(e.turn_rad) - w.turn)), 3 * kDeg);
    EXPECT_NEAR(double(e.scale), w.scale, 0.1);  // weakly observed in one lap: the position noise absorbs most of it
    EXPECT_LT(std::sqrt(e.P_xy_m2.trace()), 0.6);
    EXPECT_EQ(e.clusters, 1);
    EXPECT_GT(f->resamples(), 0);
    std::printf("offset (%.0f, %.0f, %.0f) uT: converged after %.1f m\n", offset.x(), offset.y(), offset.z(),
                double(converged_at) * 0.3);
  }
}

// Lost and found: converged on the first lap, the walk is then moved 6 m sideways where the PDR
// cannot see it. The fast average of the likelihood drops below the slow one, particles are
// re-drawn about the mean, and the filter is back on the truth by the end of the second lap; with
// the rule off (fast_rate 0) it stays lost.
TYPED_TEST(ParticleFilter, FindsTheWalkAgainAfterAKidnap) {
  using T = TypeParam;
  const TestMap<T> map;
  double err[2] = {0, 0};
  long injected[2] = {0, 0};
  for (int on = 0; on < 2; ++on) {
    ProfileWalk w;
    w.jump = Vec2d(0.0, 6.0);
    w.jump_from = w.p.size() / 2;  // the second lap
    mfm::ParticleParams<T> pp = params<T>();
    if (!on) pp.fast_rate = T(0);
    auto f = anywhere(map, pp);
    w.feed(*f, 0, w.jump_from);
    ASSERT_TRUE(f->estimate().converged);
    ASSERT_LT((f->estimate().p_xy_m.template cast<double>() - w.truth(w.jump_from - 1)).norm(), 0.6);
    w.feed(*f, w.jump_from, w.p.size());
    err[on] = (f->estimate().p_xy_m.template cast<double>() - w.truth(w.p.size() - 1)).norm();
    injected[on] = f->injected();
  }
  std::printf("after the kidnap: %.2f m with the lost-and-found (%ld particles re-drawn), %.2f m without\n", err[1],
              injected[1], err[0]);
  EXPECT_EQ(injected[0], 0);
  EXPECT_GT(injected[1], 0);
  EXPECT_LT(err[1], 1.0);
  EXPECT_GT(err[0], 3.0);
}

// A flat field tells no place from another: the particles never converge, and sigma keeps the spread.
TYPED_TEST(ParticleFilter, AFlatFieldNeverConverges) {
  using T = TypeParam;
  const TestMap<T> flat(true);
  ProfileWalk w;
  auto f = anywhere(flat, params<T>());
  w.feed(*f, 0, w.p.size(), true);
  EXPECT_FALSE(f->estimate().converged);
  EXPECT_GT(std::sqrt(f->estimate().P_xy_m2.trace()), 5.0);
}

// The walkable prior: the map valid on a 3 m band only, the walk 9 m along it; the particles that
// a wrong turn sends off the band lose their weight, so the estimate stays on it, turned right.
TYPED_TEST(ParticleFilter, ParticlesOffTheMapLoseTheirWeight) {
  using T = TypeParam;
  TestMap<T> map;
  // Valid: a 3 m wide band along the loop's south side only (y in [6.5, 9.5]).
  for (int iy = 0; iy < map.g.ny; ++iy)
    for (int ix = 0; ix < map.g.nx; ++ix) {
      const double y = 0.3 * iy;
      map.valid[static_cast<std::size_t>(map.g.linear_index(ix, iy))] = y >= 6.5 && y <= 9.5 ? 1 : 0;
    }
  ProfileWalk w;
  mfm::ParticleParams<T> pp = params<T>();
  pp.min_walk_m = T(0);
  auto f = std::make_unique<Filter<T>>(pp, map.view(), mfm::Vec2<T>(T(8), T(8)), T(1), mfm::kPi<T>);
  ASSERT_TRUE(f->is_valid());
  EXPECT_LT(f->cells(), 200);  // the band's cells within 3 m
  w.feed(*f, 0, 30);           // 9 m east along the band
  const auto& e = f->estimate();
  EXPECT_NEAR(double(e.p_xy_m.y()), 8.0, 1.0);  // on the band: the turns that leave it are gone
  EXPECT_LT(std::abs(mfm::wrap_pi(double(e.turn_rad) - w.turn)), 10 * kDeg);
}

TYPED_TEST(ParticleFilter, RefusesBadParametersAndStarts) {
  using T = TypeParam;
  const TestMap<T> map;
  const mfm::Vec2<T> c(T(15), T(15));
  const auto valid = [&](const mfm::ParticleParams<T>& pp, const mfm::Vec2<T>& p, T sigma) {
    return std::make_unique<Filter<T>>(pp, map.view(), p, sigma, mfm::kPi<T>)->is_valid();
  };
  EXPECT_TRUE(valid(params<T>(), c, T(2)));
  EXPECT_TRUE(valid(params<T>(), c, T(1e30)));  // the whole map (the cell range is clamped before its conversion)
  mfm::ParticleParams<T> pp = params<T>();
  pp.particles = 8193;  // beyond the capacity
  EXPECT_FALSE(valid(pp, c, T(2)));
  pp = params<T>();
  pp.field_sigma_uT = T(0);
  EXPECT_FALSE(valid(pp, c, T(2)));
  pp = params<T>();
  pp.converged_weight = T(1.5);
  EXPECT_FALSE(valid(pp, c, T(2)));
  pp = params<T>();
  pp.scale_min = T(1.2);
  EXPECT_FALSE(valid(pp, c, T(2)));
  EXPECT_FALSE(valid(params<T>(), c, T(0)));
  EXPECT_FALSE(valid(params<T>(), mfm::Vec2<T>(T(NAN), T(0)), T(2)));
  // No valid cell within the area (far outside the map).
  const auto off = std::make_unique<Filter<T>>(params<T>(), map.view(), mfm::Vec2<T>(T(500), T(500)), T(2), mfm::kPi<T>);
  ASSERT_FALSE(off->is_valid());
  EXPECT_STREQ(off->invalid_reason(), "no valid map cell within the start's area");
  // Not finite input is ignored.
  auto f = std::make_unique<Filter<T>>(params<T>(), map.view(), c, T(2), mfm::kPi<T>);
  EXPECT_FALSE(f->update(mfm::Vec2<T>(T(NAN), T(0)), mfm::Mat3<T>::Identity(), mfm::Vec3<T>::Zero()));
  EXPECT_EQ(f->points(), 0);
  EXPECT_FALSE(f->observe_position(c, T(0), T(9)));
}

}  // namespace
