#pragma once
// The matcher tests' shared world (test_matcher.cpp, test_matcher_search.cpp): a synthetic smooth
// field map (30 m x 30 m, 0.3 m cells) and a simulated 14 m walk with a known rigid offset of the
// PDR trajectory, a constant body-frame magnetometer bias and noise. Split in two translation
// units so that the sanitizer build compiles the typed tests on both cores.
#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <type_traits>
#include <vector>

#include "core/numdiff.hpp"
#include "mfm/frames.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/matcher.hpp"

namespace {

using mfm::MatchStatus;
constexpr double kPiD = mfm::kPi<double>;
constexpr double kDeg = kPiD / 180;

using Vec2d = Eigen::Vector2d;
template <class T>
using Xi = Eigen::Matrix<T, mfm::match::kXiDim, 1>;  // dx, dy, dtheta, ds
template <class T>
Xi<T> xi_of(double dx, double dy, double dtheta, double ds = 0) {
  Xi<T> xi;
  xi << T(dx), T(dy), T(dtheta), T(ds);
  return xi;
}
using Vec3d = Eigen::Vector3d;
using Mat3d = Eigen::Matrix3d;

/// The synthetic field [uT] (east, north, up): an Earth-like constant plus smooth anomalies with
/// length scales of 1.5-5 m (gradients of a few uT/m, as indoors).
Vec3d synthetic_field(double x, double y) {
  Vec3d B(5.0, 20.0, -40.0);
  B.x() += 8 * std::sin(0.9 * x + 0.3) * std::cos(0.7 * y) + 6 * std::exp(-((x - 12) * (x - 12) + (y - 14) * (y - 14)) / 8);
  B.y() += 7 * std::cos(0.6 * x - 0.4 * y + 1.0) + 5 * std::sin(1.3 * y + 0.2 * x);
  B.z() += 10 * std::sin(0.5 * x + 0.8 * y) * std::cos(1.1 * x - 0.2 * y) -
           8 * std::exp(-((x - 20) * (x - 20) + (y - 10) * (y - 10)) / 12);
  return B;
}

/// A 101 x 101 map of 0.3 m cells from (0, 0) to (30, 30) m, owning its storage.
template <class T>
struct TestMap {
  mfm::GridGeometry<T> g;
  std::vector<T> field;
  std::vector<std::uint8_t> valid;
  explicit TestMap(bool flat = false) {
    g.x0_m = T(0);
    g.y0_m = T(0);
    g.cell_m = T(0.3);
    g.nx = 101;
    g.ny = 101;
    field.resize(static_cast<std::size_t>(3 * g.cell_count()));
    valid.assign(static_cast<std::size_t>(g.cell_count()), 1);
    for (int iy = 0; iy < g.ny; ++iy)
      for (int ix = 0; ix < g.nx; ++ix) {
        const Vec3d B = flat ? Vec3d(5.0, 20.0, -40.0) : synthetic_field(0.3 * ix, 0.3 * iy);
        for (int c = 0; c < 3; ++c) field[static_cast<std::size_t>(3 * g.linear_index(ix, iy) + c)] = T(B[c]);
      }
  }
  mfm::GridMapView<T> view() const { return mfm::GridMapView<T>(g, field.data(), valid.data()); }
  /// The view with the corner planes of the current validity (filled anew by each call).
  mfm::GridMapView<T> view_with_corner_bits() {
    corner_bits.assign(mfm::grid_corner_bits_size(g.nx, g.ny), 0);
    mfm::grid_corner_bits_fill(g.nx, g.ny, valid.data(), corner_bits.data());
    return mfm::GridMapView<T>(g, field.data(), valid.data(), corner_bits.data());
  }
  std::vector<std::uint64_t> corner_bits;
};

inline Mat3d rot_z(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitZ()).toRotationMatrix(); }
inline Mat3d rot_x(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitX()).toRotationMatrix(); }
inline Mat3d rot_y(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitY()).toRotationMatrix(); }
inline Eigen::Matrix2d rot2(double a) { return rot_z(a).topLeftCorner<2, 2>(); }

/// A simulated walk: the true path, the PDR's view of it (offset by a rigid transform) and the
/// magnetometer.
struct Walk {
  Vec2d start{8.0, 9.0};                 // true start [m]
  Vec2d dr{1.05, -0.75};                 // true translation of the PDR trajectory [m]
  double dtheta = 5.5 * kDeg;            // true rotation of the PDR trajectory [rad]
  Vec3d bias_b{30.0, -25.0, 18.0};       // magnetometer bias, body frame [uT]
  double noise_uT = 0.3;
  unsigned seed = 1;
  double length_m = 14.5;
  double pdr_scale = 1.0;                // PDR distance / true distance (a step-length error)

  /// The transform T taking PDR positions to true ones: T(p) = R(dtheta) (p - c) / pdr_scale + c + dr,
  /// c = start.
  Vec2d to_true(const Vec2d& p_pdr) const { return rot2(dtheta) * (p_pdr - start) / pdr_scale + start + dr; }
  Vec2d to_pdr(const Vec2d& p_true) const { return rot2(-dtheta) * (p_true - start - dr) * pdr_scale + start; }

  /// True position and walking direction at arc length s: 6 m east, a quarter circle (r = 3 m) to
  /// the left, then north.
  void path(double s, Vec2d* p, double* yaw) const {
    const double l1 = 6.0, r = 3.0, l2 = 0.5 * kPiD * r;
    if (s < l1) {
      *p = start + Vec2d(s, 0);
      *yaw = 0;
    } else if (s < l1 + l2) {
      const double a = (s - l1) / r;
      *p = start + Vec2d(l1 + r * std::sin(a), r * (1 - std::cos(a)));
      *yaw = a;
    } else {
      *p = start + Vec2d(l1 + r, r + (s - l1 - l2));
      *yaw = 0.5 * kPiD;
    }
  }

  /// Feeds a profile buffer at 100 Hz, 1.2 m/s, phone pitched 50 deg with a swaying roll.
  template <class Buffer>
  void feed(Buffer& buf) const {
    using T = typename Buffer::Scalar;
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, noise_uT);
    for (int k = 0;; ++k) {
      const double t = 0.01 * k;
      const double s = 1.2 * t + 0.02 * std::sin(2 * kPiD * 1.8 * t);
      if (s > length_m) break;
      Vec2d p;
      double yaw = 0;
      path(s, &p, &yaw);
      const Mat3d C_true = rot_z(yaw - 0.5 * kPiD) * rot_x(50 * kDeg) * rot_y(3 * kDeg * std::sin(2 * kPiD * 0.9 * t));
      const Vec3d m = C_true.transpose() * synthetic_field(p.x(), p.y()) + bias_b + Vec3d(n(rng), n(rng), n(rng));
      const Vec2d p_pdr = to_pdr(p);
      const Mat3d C_pdr = rot_z(-dtheta) * C_true;
      buf.push(T(t), p_pdr.cast<T>(), C_pdr.cast<T>(), m.cast<T>());
    }
  }
};

template <class T>
using Buffer = mfm::MagProfileBuffer<T, 0, 64>;
template <class T>
using Matcher = mfm::MagMatcher<T, 64>;
template <class T>
using Workspace = typename Matcher<T>::Workspace;

template <class T>
Eigen::Matrix<T, 2, 2> pdr_cov(double sigma_m) {
  return Eigen::Matrix<T, 2, 2>::Identity() * T(sigma_m * sigma_m);
}

/// Runs the whole match of a walk; returns the matched last point's error [m] in *err_m.
template <class T>
mfm::MatchResult<T> match_walk(const TestMap<T>& map, const Walk& w, const mfm::MatchParams<T>& params,
                               double* err_m = nullptr, double sigma_xy_m = 1.0, double heading_sigma_rad = 4 * kDeg) {
  Buffer<T> buf;
  w.feed(buf);
  EXPECT_TRUE(buf.full());
  auto matcher = std::make_unique<Matcher<T>>();
  auto ws = std::make_unique<Workspace<T>>();
  EXPECT_EQ(matcher->prepare(map.view(), buf, pdr_cov<T>(sigma_xy_m), T(heading_sigma_rad), params), MatchStatus::Ok);
  const auto r = matcher->match(*ws);
  const Vec2d truth_last = w.to_true(buf.point(buf.point_count() - 1).p_xy_m.template cast<double>());
  if (err_m != nullptr) *err_m = (r.p_last_xy_m.template cast<double>() - truth_last).norm();
  return r;
}

using Scalars = mfm_test::Scalars;

}  // namespace
