// Magnetic matching core (include/mfm/matcher.hpp, Eqs. 18-29) on a synthetic smooth field map
// (30 m x 30 m, 0.3 m cells) and a simulated 14 m walk with a known offset of the PDR trajectory
// (translation and rotation), a constant body-frame magnetometer bias of tens of uT and noise:
// recovery to a fraction of a cell, the differential profile is what defeats the bias, the search
// grid follows the PDR covariance, Eq. 18's rotation sense, candidates leaving the map, a flat
// field gives no confident fix, Jacobians (Eq. 29, Eq. 26, the body-frame reference with the
// attitude term) against central differences, exhaustive equality and split invariance of the
// search, and the allocation-free path; for float and double.

// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include <gtest/gtest.h>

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
#include "mfm/grid_map.hpp"
#include "mfm/heading_prior.hpp"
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
};

Mat3d rot_z(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitZ()).toRotationMatrix(); }
Mat3d rot_x(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitX()).toRotationMatrix(); }
Mat3d rot_y(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix2d rot2(double a) { return rot_z(a).topLeftCorner<2, 2>(); }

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

template <class T>
class Matching : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Matching, Scalars);

TYPED_TEST(Matching, RecoversAKnownOffsetDespiteABodyFrameBias) {
  using T = TypeParam;
  const TestMap<T> map;
  const Walk w;
  double err = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_EQ(r.candidate_count, 21 * 21 * 25);  // 3 m and 12 deg half-widths
  EXPECT_EQ(r.candidates_skipped, 0);
  // The grid candidate is within one step, the refinement within a fraction of a cell.
  EXPECT_LT(err, 0.1) << "xi " << r.xi.transpose();
  // The free scale costs a little of the rotation's accuracy (0.3 deg without it).
  EXPECT_NEAR(double(r.xi[2]), w.dtheta, 0.5 * kDeg);
  EXPECT_NEAR(double(r.xi[mfm::match::kDs]), 0.0, 0.01);  // no step-length error in this walk
  EXPECT_NEAR(double(r.xi_grid[2]), w.dtheta, 1.0 * kDeg);
  EXPECT_GT(r.gn_iterations, 0);
  EXPECT_LT(r.sigma0_raw_uT, r.rms_before_uT);  // the refinement lowered the residual
  EXPECT_LT(double(r.sigma0_raw_uT), 1.5);      // noise 0.3 uT per sample, averaged, differenced
  EXPECT_EQ(r.sigma0_uT, T(1));                 // floored at the magnetometer noise
  // A confident, finite fix: sub-metre position noise, positive definite.
  EXPECT_TRUE(r.P_xi.allFinite());
  EXPECT_GT(r.R_xy_m2.determinant(), T(0));
  EXPECT_LT(double(r.R_xy_m2.trace()), 0.1);
  EXPECT_LT(double(r.R_last_xy_m2.trace()), 0.2);
  EXPECT_LE(r.best_score, r.second_score);
  EXPECT_GT(double(r.information_eigenvalues[0]), 1.0);
  // The first point and the fix's time.
  EXPECT_LT(r.t_last_s, T(14.5 / 1.2 + 0.1));
  EXPECT_GT(r.t_last_s, T(14.0 / 1.2));
}

TYPED_TEST(Matching, MeanRemovedDifferentialAlsoCancelsTheBias) {
  using T = TypeParam;
  const TestMap<T> map;
  const Walk w;
  mfm::MatchParams<T> params;
  params.differential = mfm::MagDifferentialMode::MeanRemoved;
  double err = 0;
  const auto r = match_walk(map, w, params, &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_LT(err, 0.1) << "xi " << r.xi.transpose();
}

// A PDR profile 10 % too long (a step-length error): the refinement's scale absorbs it and puts
// the current point right; without it the rigid fit leaves the end off by a good part of a metre.
TYPED_TEST(Matching, ScaleRefinementAbsorbsAStepLengthError) {
  using T = TypeParam;
  const TestMap<T> map;
  Walk w;
  w.pdr_scale = 1.1;
  double err_scaled = 0, err_rigid = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err_scaled);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_LT(err_scaled, 0.15) << "xi " << r.xi.transpose();
  EXPECT_NEAR(double(r.xi[mfm::match::kDs]), 1 / 1.1 - 1, 0.01);
  EXPECT_GT(double(r.P_xi(mfm::match::kDs, mfm::match::kDs)), 0.0);
  mfm::MatchParams<T> rigid;
  rigid.refine_scale = false;
  const auto r3 = match_walk(map, w, rigid, &err_rigid);
  ASSERT_EQ(r3.status, MatchStatus::Ok);
  EXPECT_EQ(r3.xi[mfm::match::kDs], T(0));
  EXPECT_EQ(r3.P_xi(mfm::match::kDs, mfm::match::kDs), T(0));
  EXPECT_GT(err_rigid, 3 * err_scaled);
  EXPECT_GT(err_rigid, 0.3);
}

// The raw body-frame field (no differential) matches without a bias but fails with one: the
// differential profile is what makes the match immune to the magnetometer's bias.
TYPED_TEST(Matching, WithoutTheDifferentialTheBiasDefeatsTheMatch) {
  using T = TypeParam;
  const TestMap<T> map;
  mfm::MatchParams<T> raw;
  raw.differential = mfm::MagDifferentialMode::None;
  Walk unbiased;
  unbiased.bias_b.setZero();
  double err_unbiased = 0, err_biased = 0, err_diff = 0;
  match_walk(map, unbiased, raw, &err_unbiased);
  EXPECT_LT(err_unbiased, 0.1);
  const Walk biased;
  const auto r_raw = match_walk(map, biased, raw, &err_biased);
  match_walk(map, biased, mfm::MatchParams<T>(), &err_diff);
  EXPECT_GT(err_biased, 0.6) << "raw match with a 44 uT bias should have been thrown off";
  EXPECT_LT(err_diff, 0.1);
  // The raw scores are dominated by the bias: |b|^2 ~ 2000 uT^2 per point.
  EXPECT_GT(double(r_raw.best_score), 100.0);
}

TYPED_TEST(Matching, SearchGridFollowsThePdrCovarianceAndHeadingSigma) {
  using T = TypeParam;
  const TestMap<T> map;
  Buffer<T> buf;
  Walk().feed(buf);
  auto m = std::make_unique<Matcher<T>>();
  const mfm::MatchParams<T> p;
  Eigen::Matrix<T, 2, 2> P;
  P << T(4), T(0.5), T(0.5), T(1);  // lambda_max = 2.5 + sqrt(2.25 + 0.25) = 4.081
  ASSERT_EQ(m->prepare(map.view(), buf, P, T(1 * kDeg), p), MatchStatus::Ok);
  EXPECT_NEAR(double(m->translation_halfwidth_m()), 3 * std::sqrt(2.5 + std::sqrt(2.5)), 1e-4);
  EXPECT_EQ(m->translation_steps(), 2 * 20 + 1);     // floor(6.06 / 0.3) = 20
  EXPECT_NEAR(double(m->rotation_halfwidth_rad()), 3 * kDeg, 1e-6);
  EXPECT_EQ(m->rotation_steps(), 7);
  EXPECT_EQ(m->candidate_count(), 41 * 41 * 7);
  // Clamped at both ends; non-finite inputs give the widest search.
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(0.01), T(0), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 7);  // 1 m
  EXPECT_EQ(m->rotation_steps(), 5);     // 2 deg
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(100), T(1), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 67);  // 10 m
  EXPECT_EQ(m->rotation_steps(), 41);     // 20 deg
  Eigen::Matrix<T, 2, 2> P_nan = pdr_cov<T>(1);
  P_nan(0, 0) = std::numeric_limits<T>::quiet_NaN();
  ASSERT_EQ(m->prepare(map.view(), buf, P_nan, std::numeric_limits<T>::quiet_NaN(), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 67);
  EXPECT_EQ(m->rotation_steps(), 41);
  // Candidate order: ix fastest, then iy, then itheta; the centre is the zero offset.
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), p), MatchStatus::Ok);
  const int nt = m->translation_steps();
  const int centre = (m->rotation_steps() / 2 * nt + nt / 2) * nt + nt / 2;
  EXPECT_LT(m->candidate_xi(centre).norm(), T(1e-6));
  const auto xi1 = m->candidate_xi(centre + 1), xi_y = m->candidate_xi(centre + nt), xi_t = m->candidate_xi(centre + nt * nt);
  EXPECT_NEAR(double(xi1[0]), 0.3, 1e-6);
  EXPECT_NEAR(double(xi_y[1]), 0.3, 1e-6);
  EXPECT_NEAR(double(xi_t[2]), kDeg, 1e-7);
  EXPECT_NEAR(double(m->candidate_xi(0)[0]), -3.0, 1e-5);
  EXPECT_NEAR(double(m->candidate_xi(m->candidate_count() - 1)[2]), 12 * kDeg, 1e-6);
}

TYPED_TEST(Matching, Eq18RotatesCounterClockwiseAboutTheFirstPoint) {
  using T = TypeParam;
  const TestMap<T> map;
  // A straight profile walking east from (10, 10).
  std::vector<mfm::MagProfilePoint<T>> pts(20);
  for (int j = 0; j < 20; ++j) {
    pts[static_cast<std::size_t>(j)].p_xy_m = mfm::Vec2<T>(T(10 + 0.3 * j), T(10));
    pts[static_cast<std::size_t>(j)].m_b_uT = mfm::Vec3<T>(T(j), T(0), T(0));
  }
  auto m = std::make_unique<Matcher<T>>();
  ASSERT_EQ(m->prepare(map.view(), pts.data(), 20, pdr_cov<T>(1), T(0.05), mfm::MatchParams<T>()), MatchStatus::Ok);
  const Xi<T> xi = xi_of<T>(0.5, -0.25, 0.5 * kPiD);
  const mfm::Vec2<T> r = m->candidate_position_xy_m(xi, 10);  // 3 m east of the first point
  EXPECT_NEAR(double(r.x()), 10 + 0.5, 1e-5);                 // turned to 3 m north of it
  EXPECT_NEAR(double(r.y()), 10 + 3 - 0.25, 1e-5);
  const mfm::Vec2<T> r0 = m->candidate_position_xy_m(xi, 0);
  EXPECT_NEAR(double(r0.x()), 10.5, 1e-5);
  EXPECT_NEAR(double(r0.y()), 9.75, 1e-5);
  // Eq. 19/21: the reference is the map field seen from the rotated body frame.
  mfm::Vec3<T> m_ref, B;
  ASSERT_EQ(m->reference_field_b(xi, 10, &m_ref), mfm::MapLookupStatus::Ok);
  ASSERT_EQ(map.view().lookup(r, &B), mfm::MapLookupStatus::Ok);
  EXPECT_LT((m_ref - mfm::rotation_about_up<T>(xi[2]).transpose() * B).norm(), T(1e-4));
  // Any point carried with the profile moves as its profile points do.
  EXPECT_LT((m->transformed_position_xy_m(xi, pts[10].p_xy_m) - r).norm(), T(1e-5));
  // The scale stretches the profile about its first point: 3 m becomes 4.5 m.
  const mfm::Vec2<T> r_s = m->candidate_position_xy_m(xi_of<T>(0.5, -0.25, 0.5 * kPiD, 0.5), 10);
  EXPECT_NEAR(double(r_s.x()), 10 + 0.5, 1e-5);
  EXPECT_NEAR(double(r_s.y()), 10 + 4.5 - 0.25, 1e-5);
}

TYPED_TEST(Matching, CandidatesLeavingTheMapAreSkipped) {
  using T = TypeParam;
  const TestMap<T> map;
  Walk w;
  w.start = Vec2d(1.6, 9.0);  // the walk starts 1.6 m from the map's west edge
  double err = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_GT(r.candidates_skipped, 0);
  EXPECT_LT(r.candidates_skipped, r.candidate_count);
  EXPECT_EQ(r.candidates_evaluated + r.candidates_skipped, r.candidate_count);
  EXPECT_LT(err, 0.1);

  // Allowing 20 % of the points off the map scores some of the skipped candidates.
  mfm::MatchParams<T> lenient;
  lenient.min_valid_fraction = T(0.8);
  const auto r2 = match_walk(map, w, lenient, &err);
  EXPECT_LT(r2.candidates_skipped, r.candidates_skipped);
  EXPECT_LT(err, 0.1);

  // A profile entirely off the map: nothing to score.
  Buffer<T> buf;
  Walk far;
  far.start = Vec2d(60, 60);
  far.feed(buf);
  auto m = std::make_unique<Matcher<T>>();
  auto ws = std::make_unique<Workspace<T>>();
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>()), MatchStatus::Ok);
  const auto none = m->match(*ws);
  EXPECT_EQ(none.status, MatchStatus::NoValidCandidate);
  EXPECT_EQ(none.candidates_skipped, m->candidate_count());
  EXPECT_EQ(none.candidates_evaluated, 0);
  EXPECT_EQ(none.best_index, -1);
}

TYPED_TEST(Matching, FlatFieldGivesNoConfidentFix) {
  using T = TypeParam;
  const TestMap<T> flat(true);
  const Walk w;
  const auto r = match_walk(flat, w, mfm::MatchParams<T>());
  EXPECT_EQ(r.status, MatchStatus::NotObservable);
  EXPECT_TRUE(r.P_xi.allFinite());
  EXPECT_TRUE(r.R_xy_m2.allFinite());
  EXPECT_TRUE(r.R_last_xy_m2.allFinite());
  EXPECT_TRUE(r.p_last_xy_m.allFinite());
  // Both position directions get the unobservable variance (100 m sigma), never a small one.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<T, 2, 2>> es(r.R_xy_m2);
  EXPECT_GE(double(es.eigenvalues()[0]), 1e4 * 0.99);
  EXPECT_EQ(r.information_eigenvalues[0], T(0));
  EXPECT_GE(r.sigma0_uT, T(1));
}

TYPED_TEST(Matching, ProfileTooShortAndInvalidInput) {
  using T = TypeParam;
  const TestMap<T> map;
  std::vector<mfm::MagProfilePoint<T>> pts(12);
  for (int j = 0; j < 12; ++j) pts[static_cast<std::size_t>(j)].p_xy_m = mfm::Vec2<T>(T(10 + 0.3 * j), T(10));
  auto m = std::make_unique<Matcher<T>>();
  auto ws = std::make_unique<Workspace<T>>();
  const mfm::MatchParams<T> p;  // min_points 10
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 9, pdr_cov<T>(1), T(0.05), p), MatchStatus::ProfileTooShort);
  EXPECT_EQ(m->candidate_count(), 0);
  EXPECT_EQ(m->match(*ws).status, MatchStatus::ProfileTooShort);
  EXPECT_EQ(m->score_candidate(0, *ws).status, mfm::CandidateStatus::BadIndex);
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), p), MatchStatus::Ok);
  EXPECT_EQ(m->score_candidate(-1, *ws).status, mfm::CandidateStatus::BadIndex);
  EXPECT_EQ(m->score_candidate(m->candidate_count(), *ws).status, mfm::CandidateStatus::BadIndex);
  pts[3].m_b_uT.x() = std::numeric_limits<T>::quiet_NaN();
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), p), MatchStatus::InvalidInput);
  mfm::MatchParams<T> bad;
  bad.translation_step_m = T(0);
  EXPECT_FALSE(bad.is_valid());
  pts[3].m_b_uT.x() = T(0);
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), bad), MatchStatus::InvalidInput);
}

/// A prepared matcher on the standard walk, with xi near the truth for the Jacobian tests.
template <class T>
struct Prepared {
  TestMap<T> map;
  Walk w;
  Buffer<T> buf;
  std::unique_ptr<Matcher<T>> m = std::make_unique<Matcher<T>>();
  std::unique_ptr<Workspace<T>> ws = std::make_unique<Workspace<T>>();
  Prepared() {
    w.feed(buf);
    EXPECT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>()), MatchStatus::Ok);
  }
  /// Whether r lies at least `margin` (fraction of a cell) from every cell-centre line.
  bool away_from_kinks(const mfm::Vec2<T>& r, double margin) const {
    const auto frac = [](double u) { return u - std::floor(u); };
    const double fx = frac(double(r.x()) / 0.3), fy = frac(double(r.y()) / 0.3);
    return fx > margin && fx < 1 - margin && fy > margin && fy < 1 - margin;
  }
};

TYPED_TEST(Matching, JacobiansMatchCentralDifferences) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  // Margin from the cell-centre lines, as a fraction of a cell: the difference step times the
  // largest lever arm (14 m) plus the step itself, with room to spare.
  const double margin = std::is_same<T, float>::value ? 0.3 : 0.05;
  int checked = 0;
  for (const Xi<T>& xi : {xi_of<T>(0.9, -0.6, 5 * kDeg, 0.04), xi_of<T>(1.07, -0.52, -3 * kDeg, -0.07),
                          xi_of<T>(-0.4, 0.13, 8 * kDeg, 0.0), xi_of<T>(0.2, 0.2, 0, 0.1)}) {
  for (int j = 0; j < m.point_count(); ++j) {
    // Eq. 29 is smooth everywhere.
    Eigen::Matrix<T, 2, 4> A;
    const mfm::Vec2<T> r = m.candidate_position_xy_m(xi, j, &A);
    const auto pos = [&](const Xi<T>& x) -> mfm::Vec2<T> { return m.candidate_position_xy_m(x, j); };
    EXPECT_TRUE(mfm::test::jacobian_matches(A, pos, xi)) << j;
    // The interpolant has kinks on the cell-centre lines: probe only points well inside a cell.
    if (!s.away_from_kinks(r, margin)) continue;
    ++checked;
    mfm::Vec3<T> m_ref;
    Eigen::Matrix<T, 3, 4> J;
    ASSERT_EQ(m.reference_field_b(xi, j, &m_ref, &J), mfm::MapLookupStatus::Ok);
    const auto ref = [&](const Xi<T>& x) -> mfm::Vec3<T> {
      mfm::Vec3<T> v = mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
      m.reference_field_b(x, j, &v);
      return v;
    };
    EXPECT_TRUE(mfm::test::jacobian_matches(J, ref, xi)) << j;
    // Without the attitude term (the paper's Jacobian) the dtheta column is wrong.
    Eigen::Matrix<T, 3, 4> H;
    ASSERT_EQ(m.eq26_block(xi, j, &H), mfm::MapLookupStatus::Ok);
    const auto B_n = [&](const Xi<T>& x) -> mfm::Vec3<T> {
      mfm::Vec3<T> v = mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
      Eigen::Matrix<T, 3, 2> G;  // unused; with it GCC 12 sees every corner of the lookup filled
      s.map.view().lookup(m.candidate_position_xy_m(x, j), &v, &G);
      return v;
    };
    EXPECT_TRUE(mfm::test::jacobian_matches(H, B_n, xi)) << j;  // Eq. 26
    using Mat34 = Eigen::Matrix<T, 3, 4>;
    const Mat34 without_attitude =
        m.reference_field_b(xi, j, &m_ref) == mfm::MapLookupStatus::Ok
            ? Mat34(s.buf.point(j).C_b_n.transpose() * mfm::rotation_about_up<T>(xi[2]).transpose() * H)
            : Mat34(Mat34::Zero());
    EXPECT_LT((without_attitude.template leftCols<2>() - J.template leftCols<2>()).norm(), T(1e-3) * (T(1) + J.norm()));
    EXPECT_LT((without_attitude.col(3) - J.col(3)).norm(), T(1e-3) * (T(1) + J.norm()));  // the scale: no attitude term
    EXPECT_GT((without_attitude.col(2) - J.col(2)).norm(), T(1));  // |B| ~ 50 uT per rad
  }
  }
  EXPECT_GE(checked, 10);
}

// The Gauss-Newton objective's gradient -2 g matches central differences of its cost (double
// only: with float's step the points cross the interpolant's kinks).
TYPED_TEST(Matching, RefinementGradientMatchesTheCost) {
  using T = TypeParam;
  if constexpr (std::is_same<T, double>::value) {
    const Prepared<T> s;
    const auto& m = *s.m;
    std::vector<int> points(static_cast<std::size_t>(m.point_count()));
    for (int j = 0; j < m.point_count(); ++j) points[static_cast<std::size_t>(j)] = j;
    const Xi<T> xi = xi_of<T>(0.9, -0.6, 5 * kDeg, 0.03);
    T cost = 0;
    Eigen::Matrix<T, 4, 4> JtJ;
    Xi<T> g;
    int n = 0;
    ASSERT_TRUE(m.gn_evaluate(xi, points.data(), m.point_count(), *s.ws, &cost, &JtJ, &g, &n));
    EXPECT_EQ(n, m.point_count() - 1);
    const auto f = [&](const Xi<T>& x) -> Eigen::Matrix<T, 1, 1> {
      T c = 0;
      Eigen::Matrix<T, 4, 4> A;
      Xi<T> b;
      int k = 0;
      EXPECT_TRUE(m.gn_evaluate(x, points.data(), m.point_count(), *s.ws, &c, &A, &b, &k));
      return Eigen::Matrix<T, 1, 1>(c);
    };
    const Eigen::Matrix<T, 1, 4> grad = -2 * g.transpose();
    EXPECT_TRUE(mfm::test::jacobian_matches(grad, f, xi, 1e-4, 1e-6));
  }
}

TYPED_TEST(Matching, SearchEqualsTheExhaustiveMinimum) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  // Brute force without abandoning.
  int best = -1, evaluated = 0, skipped = 0;
  T best_score = std::numeric_limits<T>::infinity(), second = best_score;
  for (int i = 0; i < m.candidate_count(); ++i) {
    const auto c = m.score_candidate(i, *s.ws);
    ASSERT_NE(c.status, mfm::CandidateStatus::Abandoned);
    if (c.status == mfm::CandidateStatus::LeftMap) {
      ++skipped;
      continue;
    }
    ++evaluated;
    if (c.score < best_score) {
      second = best_score;
      best_score = c.score;
      best = i;
    } else if (c.score < second) {
      second = c.score;
    }
  }
  const auto r = m.search(*s.ws);
  EXPECT_EQ(r.best_index, best);
  EXPECT_EQ(r.best_score, best_score);
  EXPECT_EQ(r.second_score, second);
  EXPECT_EQ(r.evaluated, evaluated);
  EXPECT_EQ(r.skipped, skipped);
  EXPECT_GT(r.abandoned, r.evaluated / 2);  // early abandon does prune most of the grid
}

TYPED_TEST(Matching, ResultIsIdenticalForAnySplitOfTheCandidateRange) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  const auto whole = m.search(*s.ws);
  mfm::MatchParams<T> no_abandon = m.params();
  no_abandon.early_abandon = false;
  auto m2 = std::make_unique<Matcher<T>>();
  ASSERT_EQ(m2->prepare(s.map.view(), s.buf, pdr_cov<T>(1), T(4 * kDeg), no_abandon), MatchStatus::Ok);
  const auto exhaustive = m2->search(*s.ws);
  const auto same = [](const mfm::MatchSearchResult<T>& a, const mfm::MatchSearchResult<T>& b) {
    return a.best_index == b.best_index && a.best_score == b.best_score && a.second_score == b.second_score &&
           a.evaluated == b.evaluated && a.skipped == b.skipped;
  };
  EXPECT_TRUE(same(whole, exhaustive));
  EXPECT_EQ(exhaustive.abandoned, 0);

  std::mt19937 rng(17);
  const int n = m.candidate_count();
  for (int trial = 0; trial < 6; ++trial) {
    // Random cut points (empty pieces included), merged in a random order, folded left or pairwise.
    std::uniform_int_distribution<int> cut(0, n), pieces_d(1, 9);
    std::vector<int> cuts = {0, n};
    const int n_pieces = pieces_d(rng);
    for (int i = 1; i < n_pieces; ++i) cuts.push_back(cut(rng));
    if (trial == 0) cuts.push_back(whole.best_index);   // a piece starting at the best
    if (trial == 1) cuts.push_back(whole.best_index + 1);  // a piece ending at the best
    std::sort(cuts.begin(), cuts.end());
    std::vector<mfm::MatchSearchResult<T>> parts;
    for (std::size_t i = 0; i + 1 < cuts.size(); ++i) parts.push_back(m.search(cuts[i], cuts[i + 1], *s.ws));
    std::shuffle(parts.begin(), parts.end(), rng);
    mfm::MatchSearchResult<T> left;
    for (const auto& p : parts) left = mfm::merge_search_results(left, p);
    EXPECT_TRUE(same(left, whole)) << "trial " << trial << " left fold";
    while (parts.size() > 1) {
      std::vector<mfm::MatchSearchResult<T>> next;
      for (std::size_t i = 0; i + 1 < parts.size(); i += 2) next.push_back(mfm::merge_search_results(parts[i + 1], parts[i]));
      if (parts.size() % 2 == 1) next.push_back(parts.back());
      parts.swap(next);
    }
    EXPECT_TRUE(same(parts[0], whole)) << "trial " << trial << " pairwise";
    // And the refined result from the merged search is the same fix.
    const auto a = m.finish(parts[0], *s.ws), b = m.finish(whole, *s.ws);
    EXPECT_EQ(a.xi, b.xi);
    EXPECT_EQ(a.P_xi, b.P_xi);
  }
  // Merging with an empty result changes nothing, in either order.
  EXPECT_TRUE(same(mfm::merge_search_results(whole, mfm::MatchSearchResult<T>()), whole));
  EXPECT_TRUE(same(mfm::merge_search_results(mfm::MatchSearchResult<T>(), whole), whole));
  // Ties go to the lower index whatever the order.
  mfm::MatchSearchResult<T> a, b;
  mfm::add_scored_candidate(a, 7, T(2));
  mfm::add_scored_candidate(b, 3, T(2));
  mfm::add_scored_candidate(b, 9, T(5));
  EXPECT_EQ(mfm::merge_search_results(a, b).best_index, 3);
  EXPECT_EQ(mfm::merge_search_results(b, a).best_index, 3);
  EXPECT_EQ(mfm::merge_search_results(a, b).second_score, T(2));
}

TYPED_TEST(Matching, SearchScoreAndFinishDoNotAllocate) {
  using T = TypeParam;
  Prepared<T> s;
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  auto m = std::make_unique<Matcher<T>>();
  mfm::MatchResult<T> r;
  const int allocations = mfm_test::eigen_allocations_in([&] {
    m->prepare(s.map.view(), s.buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>());
    const auto part = m->search(0, m->candidate_count() / 3, *s.ws);
    const auto c = m->score_candidate(m->candidate_count() / 2, *s.ws);
    (void)c;
    r = m->finish(mfm::merge_search_results(part, m->search(m->candidate_count() / 3, m->candidate_count(), *s.ws)), *s.ws);
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(r.status, MatchStatus::Ok);
}

}  // namespace
