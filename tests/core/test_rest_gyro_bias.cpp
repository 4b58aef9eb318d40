// Gyro bias at rest (rest_gyro_bias.hpp) and its use in the PDR (pdr.hpp), for float and double, on
// a synthetic phone in a standing walker's hand: the hand wobbles by a few degrees at 0.5-1.5 Hz,
// the gyro has a large bias (as some IPIN 2023 phones before the OS calibrated theirs), the
// accelerometer reads gravity and the hand's small accelerations, the magnetometer a fixed field
// with a residual hard iron.

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "eigen_malloc_guard.hpp"
#include "mfm/pdr.hpp"
#include "mfm/rest_gyro_bias.hpp"

namespace {

constexpr double kPiD = mfm::kPi<double>;
constexpr double kG = 9.80665;

template <class T>
class RestGyroBias : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(RestGyroBias, Scalars);

/// One sample of the synthetic phone.
struct Sample {
  double t;
  Eigen::Vector3d w_b, f_b, m_b;  // measured rate (mean over the interval to the previous sample), force, field
};

/// A phone held in the reading pose (yaw 0.4, pitched 50 deg) from t0 to t1 at 100 Hz, the hand
/// wobbling by `wobble_rad` about each axis, turning about the vertical at `turn_radps`, with gyro
/// bias b. The field is the same everywhere (the walker stands), plus a 2 uT hard iron.
std::vector<Sample> hand(double t0, double t1, const Eigen::Vector3d& b, double wobble_rad, double turn_radps,
                         unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Matrix3d C0 = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(50 * kPiD / 180, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  const Eigen::Vector3d m_n(0.0, 20.0, -42.0), hard_iron(1.2, -1.0, 1.2);
  const auto C_b_n = [&](double t) {
    const Eigen::Vector3d phi(wobble_rad * std::sin(2 * kPiD * 0.7 * t), wobble_rad * std::sin(2 * kPiD * 1.3 * t + 1),
                              wobble_rad * std::sin(2 * kPiD * 0.5 * t + 2));
    return Eigen::Matrix3d(Eigen::AngleAxisd(turn_radps * (t - t0), Eigen::Vector3d::UnitZ()) * C0 *
                           mfm::so3_exp<double>(phi));
  };
  std::vector<Sample> s;
  const double dt = 0.01;
  for (double t = t0 + dt; t <= t1 + 1e-9; t += dt) {
    const Eigen::Matrix3d Ca = C_b_n(t - dt), Cb = C_b_n(t);
    const Eigen::AngleAxisd d(Eigen::Matrix3d(Ca.transpose() * Cb));
    Sample x;
    x.t = t;
    x.w_b = d.axis() * d.angle() / dt + b + 0.02 * Eigen::Vector3d(n(gen), n(gen), n(gen));
    x.f_b = Cb.transpose() * Eigen::Vector3d(0, 0, kG) + 0.05 * Eigen::Vector3d(n(gen), n(gen), n(gen));
    x.m_b = Cb.transpose() * m_n + hard_iron + 0.3 * Eigen::Vector3d(n(gen), n(gen), n(gen));
    s.push_back(x);
  }
  return s;
}

/// Feeds the samples to a RestGyroBias (the magnetometer at 50 Hz unless `with_mag` is false).
template <class T>
std::vector<mfm::RestGyroBiasObservation<T>> run(const std::vector<Sample>& s, bool with_mag, bool still = true) {
  mfm::RestGyroBias<T> rb;
  std::vector<mfm::RestGyroBiasObservation<T>> out;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (with_mag && k % 2 == 0) rb.push_magnetometer(T(s[k].t), s[k].m_b.cast<T>());
    mfm::RestGyroBiasObservation<T> o;
    if (rb.push(T(s[k].t), T(0.01), s[k].w_b.cast<T>(), s[k].f_b.cast<T>(), still, &o)) out.push_back(o);
  }
  // The end of the still period: its remainder, if long enough.
  mfm::RestGyroBiasObservation<T> o;
  if (rb.push(T(s.back().t + 0.01), T(0.01), s.back().w_b.cast<T>(), s.back().f_b.cast<T>(), false, &o)) out.push_back(o);
  return out;
}

TYPED_TEST(RestGyroBias, RecoversALargeBiasInAWobblingHand) {
  using T = TypeParam;
  const Eigen::Vector3d b(0.06, -0.05, 0.03);
  const auto s = hand(0.0, 20.0, b, 5 * kPiD / 180, 0.0, 1);
  // The hand's wobble puts the mean rate over a second far off the bias: what the estimate removes.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& x : s)
    if (x.t >= 1.0 && x.t < 2.0) mean += x.w_b, ++n;
  mean /= n;
  EXPECT_GT((mean - b).norm(), 0.05);

  const auto obs = run<T>(s, true);
  // 0.5 s to settle, then 4 segments of 4 s and the remainder (3.5 s, less 0.5-1 s).
  ASSERT_EQ(obs.size(), 5u);
  for (const auto& o : obs) {
    const Eigen::Vector3d e = o.b_g_radps.template cast<double>() - b;
    const double sigma = std::sqrt(double(o.R_radps2.trace()) / 3);
    EXPECT_LT(e.norm(), 3 * sigma) << "segment of " << o.duration_s << " s: error " << e.transpose();
    EXPECT_LT(e.norm(), 0.012) << "segment of " << o.duration_s << " s";
    EXPECT_LT(double(o.rotation_rad), 20 * kPiD / 180);
  }
  EXPECT_NEAR(double(obs.front().duration_s), 4.0, 0.02);
  EXPECT_GE(double(obs.back().duration_s), 2.0);
  EXPECT_LE(double(obs.back().duration_s), 3.0 + 1e-3);
  // The covariance: v = 2 sigma^2 / T^2 per direction, and M = (2 I - g g^T - f f^T) / v for
  // gravity and the field 25 deg apart: v / 2 normal to both, v / (1 - cos 25 deg) (10.7 v) for
  // the weakest combination, nearly the rotation about gravity.
  const double v4 = 2 * 0.02 * 0.02 / 16, c25 = 1 - std::cos(25 * kPiD / 180);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(obs.front().R_radps2.template cast<double>());
  EXPECT_NEAR(es.eigenvalues()(0), 0.5 * v4, 0.1 * v4);
  EXPECT_NEAR(es.eigenvalues()(2), v4 / c25, 0.1 * v4 / c25);
}

TYPED_TEST(RestGyroBias, NeedsAFreshMagnetometerAndAStillPhone) {
  using T = TypeParam;
  const auto s = hand(0.0, 12.0, Eigen::Vector3d(0.01, 0.0, 0.0), 2 * kPiD / 180, 0.0, 2);
  EXPECT_TRUE(run<T>(s, false).empty());
  EXPECT_TRUE(run<T>(s, true, false).empty());
  EXPECT_EQ(run<T>(s, true).size(), 3u);
}

TYPED_TEST(RestGyroBias, SkipsASegmentThatTurnsTooMuch) {
  using T = TypeParam;
  // 15 deg/s about the vertical: 60 deg per segment, 30 deg for the remainder, over the bound.
  const auto s = hand(0.0, 12.0, Eigen::Vector3d(0.01, 0.0, 0.0), 1 * kPiD / 180, 15 * kPiD / 180, 3);
  EXPECT_TRUE(run<T>(s, true).empty());
  // 2 deg/s: 8 deg per segment, used, and the turn is not taken for bias.
  const auto slow = hand(0.0, 12.0, Eigen::Vector3d(0.01, 0.0, 0.0), 1 * kPiD / 180, 2 * kPiD / 180, 4);
  const auto obs = run<T>(slow, true);
  ASSERT_FALSE(obs.empty());
  for (const auto& o : obs) EXPECT_LT((o.b_g_radps.template cast<double>() - Eigen::Vector3d(0.01, 0, 0)).norm(), 0.005);
}

/// Feeds the samples to a PDR (magnetometer at 50 Hz unless `with_mag` is false).
template <class T>
void feed(mfm::Pdr<T>& pdr, const std::vector<Sample>& s, bool with_mag) {
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (with_mag && k % 2 == 0) pdr.push_magnetometer(T(s[k].t), s[k].m_b.cast<T>());
    mfm::ImuEpoch<T> e;
    e.t_s = T(s[k].t);
    e.w_b_radps = s[k].w_b.cast<T>();
    e.f_b_mps2 = s[k].f_b.cast<T>();
    pdr.push(e);
  }
}

TYPED_TEST(RestGyroBias, PdrLearnsTheBiasWhereTheGyroSaysTheHandMoves) {
  using T = TypeParam;
  const Eigen::Vector3d b(0.06, -0.05, 0.03);
  const auto s = hand(0.0, 30.0, b, 3 * kPiD / 180, 0.0, 5);
  mfm::Pdr<T> with, without;
  feed(with, s, true);
  feed(without, s, false);
  ASSERT_TRUE(with.aligned());
  EXPECT_GE(with.counters().rest_bias_updates, 4);
  EXPECT_EQ(without.counters().rest_bias_updates, 0);
  const double e_with = (with.filter().nominal.b_g.template cast<double>() - b).norm();
  const double e_without = (without.filter().nominal.b_g.template cast<double>() - b).norm();
  EXPECT_LT(e_with, 0.008);
  // Without the field only the levelling sees the bias, and not its part along gravity.
  EXPECT_GT(e_without, 2 * e_with);
}

TYPED_TEST(RestGyroBias, PdrRedoesATimeoutAlignmentAtTheFirstStillPeriod) {
  using T = TypeParam;
  // 12 s of a phone being handled (never still: the alignment times out on the mean force of a
  // phone lying flat), then held still in the reading pose.
  mfm::Pdr<T> pdr;
  std::mt19937 gen(6);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int k = 1; k <= 1200; ++k) {
    mfm::ImuEpoch<T> e;
    e.t_s = T(0.01 * k);
    e.f_b_mps2 = mfm::Vec3<T>(T(2 * n(gen)), T(2 * n(gen)), T(kG + 2 * n(gen)));
    pdr.push(e);
  }
  ASSERT_TRUE(pdr.aligned());
  EXPECT_EQ(pdr.counters().realignments, 0);
  const auto s = hand(12.0, 20.0, Eigen::Vector3d::Zero(), 0.5 * kPiD / 180, 0.0, 7);
  feed(pdr, s, true);
  EXPECT_EQ(pdr.counters().realignments, 1);
  const mfm::Vec3<T> up_b = pdr.filter().nominal.ins.C_b_n.transpose() * mfm::Vec3<T>::UnitZ();
  EXPECT_GT(double(up_b.dot(s.back().f_b.normalized().cast<T>())), std::cos(1.5 * kPiD / 180));
}

TYPED_TEST(RestGyroBias, PerSamplePathIsAllocationFree) {
  using T = TypeParam;
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  const auto s = hand(0.0, 10.0, Eigen::Vector3d(0.02, 0.01, 0.0), 2 * kPiD / 180, 0.0, 8);
  mfm::Pdr<T> pdr;
  const int allocations = mfm_test::eigen_allocations_in([&] { feed(pdr, s, true); });
  EXPECT_EQ(allocations, 0);
  EXPECT_GE(pdr.counters().rest_bias_updates, 1);
}

}  // namespace
