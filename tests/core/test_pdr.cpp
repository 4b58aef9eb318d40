// PDR core (step_detector.hpp, still_detector.hpp, imu_sync.hpp, heading_prior.hpp, pdr.hpp) on
// synthetic signals with known answers, for float and double: steps of a sinusoidal gait, the still
// detector, pairing of 50 Hz / 100 Hz streams pushed out of order, gaps, the heading priors, and
// the allocation-free per-sample path.

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <type_traits>
#include <vector>

#include "mfm/heading_prior.hpp"
#include "mfm/pdr.hpp"

namespace {

constexpr double kPiD = mfm::kPi<double>;
constexpr double kG = 9.80665;

template <class T>
class Pdr : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(Pdr, Scalars);

/// A phone in the reading pose: yaw (ENU) then pitched up by `pitch` about its x axis.
template <class T>
mfm::Mat3<T> reading_pose(double yaw, double pitch) {
  return (Eigen::AngleAxis<T>(T(yaw), mfm::Vec3<T>::UnitZ()) * Eigen::AngleAxis<T>(T(pitch), mfm::Vec3<T>::UnitX()))
      .toRotationMatrix();
}

/// Specific force of a phone at rest with attitude C_b_n.
template <class T>
mfm::Vec3<T> at_rest_f(const mfm::Mat3<T>& C_b_n) {
  return C_b_n.transpose() * mfm::Vec3<T>(T(0), T(0), T(kG));
}

TYPED_TEST(Pdr, StepDetectorCountsASinusoidalGait) {
  using T = TypeParam;
  mfm::StepDetector<T> det;
  const double f_step = 1.8, rate = 100, A = 1.5;
  std::mt19937 gen(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  int steps = 0;
  std::vector<double> intervals;
  for (int k = 0; k < int(20 * rate); ++k) {
    const double t = k / rate;
    const double a = kG + A * std::sin(2 * kPiD * f_step * t) + noise(gen);
    const auto ev = det.push(T(t), mfm::Vec3<T>(T(0), T(a * 0.6), T(a * 0.8)));
    if (ev.step) {
      ++steps;
      if (ev.interval_s > T(0)) intervals.push_back(double(ev.interval_s));
    }
  }
  // 36 periods; the slow mean needs about one period to settle.
  EXPECT_GE(steps, 34);
  EXPECT_LE(steps, 36);
  for (double dt : intervals) EXPECT_NEAR(dt, 1 / f_step, 0.03);
}

TYPED_TEST(Pdr, StepDetectorIgnoresAStillPhone) {
  using T = TypeParam;
  mfm::StepDetector<T> det;
  std::mt19937 gen(4);
  std::normal_distribution<double> noise(0.0, 0.05);
  int steps = 0;
  for (int k = 0; k < 2000; ++k)
    steps += det.push(T(k * 0.01), mfm::Vec3<T>(T(noise(gen)), T(noise(gen)), T(kG + noise(gen)))).step ? 1 : 0;
  EXPECT_EQ(steps, 0);
}

TYPED_TEST(Pdr, StepLengthModelIsLinearInFrequencyAndClamped) {
  using T = TypeParam;
  const mfm::StepLengthModel<T> m;
  EXPECT_NEAR(m.length_m(T(0.5)), m.a_m + m.b_m_per_hz * T(2), T(1e-6));
  EXPECT_GT(m.length_m(T(0.45)), m.length_m(T(0.6)));  // faster cadence, longer step
  EXPECT_EQ(m.length_m(T(0.01)), m.max_length_m);
  EXPECT_TRUE(m.is_walking_interval(T(0.55)));
  EXPECT_FALSE(m.is_walking_interval(T(3.0)));
}

TYPED_TEST(Pdr, AStepGivesTheSpeedOnlyInARegularGait) {
  using T = TypeParam;
  mfm::StepLengthModel<T> m;
  EXPECT_FALSE(m.is_regular_step(T(0.6), T(0)));     // the first interval after a pause or the start
  EXPECT_FALSE(m.is_regular_step(T(0.6), T(2.0)));   // the first step after a pause
  EXPECT_TRUE(m.is_regular_step(T(0.6), T(0.55)));
  EXPECT_TRUE(m.is_regular_step(T(0.6), T(0.85)));   // 1.42 x
  EXPECT_FALSE(m.is_regular_step(T(0.38), T(0.6)));  // 1.58 x
  EXPECT_FALSE(m.is_regular_step(T(1.5), T(1.4)));   // not a walking interval at all
  m.cadence_ratio_max = T(0);                        // off: any walking interval
  EXPECT_TRUE(m.is_regular_step(T(0.6), T(0)));
  EXPECT_TRUE(m.is_regular_step(T(0.38), T(0.6)));
}

TYPED_TEST(Pdr, StillDetectorSeparatesRestFromWalking) {
  using T = TypeParam;
  mfm::StillDetector<T> det;
  std::mt19937 gen(5);
  std::normal_distribution<double> noise(0.0, 0.03);
  bool still = false;
  for (int k = 0; k < 200; ++k)
    still = det.push(T(k * 0.01), mfm::Vec3<T>(T(noise(gen)), T(6), T(7.8)), mfm::Vec3<T>::Constant(T(noise(gen))));
  EXPECT_TRUE(still);
  for (int k = 200; k < 400; ++k) {
    const double t = k * 0.01;
    const double a = kG + 1.2 * std::sin(2 * kPiD * 1.8 * t);
    still = det.push(T(t), mfm::Vec3<T>(T(0), T(a * 0.6), T(a * 0.8)), mfm::Vec3<T>(T(0.3), T(0), T(0)));
  }
  EXPECT_FALSE(still);
}

// 100 Hz gyro, 50 Hz accelerometer with a linear specific force: the epochs are at the gyro times
// with the accelerometer interpolated exactly, whichever stream is pushed first.
TYPED_TEST(Pdr, SynchronizerInterpolatesTheSlowerStream) {
  using T = TypeParam;
  mfm::ImuSynchronizer<T> sync(T(0.25));
  const auto f_of = [](double t) { return mfm::Vec3<T>(T(t), T(2 * t), T(kG)); };
  std::vector<mfm::ImuEpoch<T>> out;
  mfm::ImuEpoch<T> e;
  // Push 0.2 s of accelerometer ahead of the gyro (as a sensor batch would).
  for (int k = 0; k <= 10; ++k) sync.push_acc(T(k * 0.02), f_of(k * 0.02));
  for (int k = 0; k < 20; ++k) {
    sync.push_gyro(T(k * 0.01 + 0.003), mfm::Vec3<T>(T(k), T(0), T(0)));
    while (sync.pop(&e)) out.push_back(e);
  }
  ASSERT_EQ(out.size(), 20u);  // every gyro time (0.003 .. 0.193 s) has an accelerometer sample after it
  for (const auto& ep : out) EXPECT_LT((ep.f_b_mps2 - f_of(double(ep.t_s))).norm(), T(1e-4));
  EXPECT_EQ(sync.push_gyro(T(0.1), mfm::Vec3<T>::Zero()), mfm::SamplePush::NotIncreasing);
  EXPECT_EQ(sync.push_acc(T(NAN), mfm::Vec3<T>::Zero()), mfm::SamplePush::NotFinite);
  // Beyond the physical limits (types.hpp sensor_limits; found by fuzzing: an accelerometer
  // sample of 1e30 m/s^2 drove the filter to a position of 1e26 m with a sigma of 0 in float).
  EXPECT_EQ(sync.push_acc(T(0.3), mfm::Vec3<T>(T(0), T(2001), T(0))), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(sync.push_gyro(T(0.3), mfm::Vec3<T>(T(-101), T(0), T(0))), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(sync.push_gyro(T(2e10), mfm::Vec3<T>::Zero()), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(sync.push_acc(T(0.3), mfm::Vec3<T>(T(0), T(1999), T(0))), mfm::SamplePush::Accepted);
  EXPECT_EQ(sync.counters().rejected, 5);
}

TYPED_TEST(Pdr, SynchronizerDoesNotInterpolateAcrossAnAccelerometerGap) {
  using T = TypeParam;
  mfm::ImuSynchronizer<T> sync(T(0.25));
  mfm::ImuEpoch<T> e;
  int emitted = 0;
  sync.push_acc(T(0), mfm::Vec3<T>(T(0), T(0), T(kG)));
  sync.push_acc(T(1.0), mfm::Vec3<T>(T(0), T(0), T(kG)));  // 1 s without accelerometer samples
  for (int k = 1; k < 100; ++k) sync.push_gyro(T(k * 0.01), mfm::Vec3<T>::Zero());
  while (sync.pop(&e)) ++emitted;
  EXPECT_EQ(emitted, 0);
  EXPECT_EQ(sync.counters().gyro_dropped, 99);
}

TYPED_TEST(Pdr, HeadingPriorsFromOrientationAndMagnetometer) {
  using T = TypeParam;
  const double yaw = 0.7, pitch = 50 * kPiD / 180, decl = 3 * kPiD / 180;
  const mfm::Mat3<T> C = reading_pose<T>(yaw, pitch);
  T psi_true = 0;
  ASSERT_TRUE(mfm::device_heading<T>(C, &psi_true));
  // Orientation referred to magnetic north: the world frame turned by -decl about up.
  const mfm::Mat3<T> C_mag = mfm::rotation_about_up<T>(T(decl)) * C;
  T psi = 0;
  ASSERT_TRUE(mfm::heading_from_orientation(mfm::Quat<T>(C_mag), T(decl), &psi));
  EXPECT_NEAR(psi, psi_true, T(1e-4));
  // Field of inclination 65 deg towards magnetic north (ENU yaw pi/2 - decl), measured in b.
  const double incl = 65 * kPiD / 180, az = kPiD / 2 - decl;
  const mfm::Vec3<T> B_n(T(std::cos(incl) * std::cos(az)), T(std::cos(incl) * std::sin(az)), T(-std::sin(incl)));
  const mfm::Vec3<T> m_b = C.transpose() * B_n * T(48);
  const mfm::Mat3<T> C_wrong_yaw = mfm::rotation_about_up<T>(T(2.0)) * C;  // tilt right, yaw arbitrary
  ASSERT_TRUE(mfm::heading_from_magnetometer(C_wrong_yaw, m_b, T(decl), &psi));
  EXPECT_NEAR(psi, psi_true, T(1e-4));
}

/// Feeds a phone at rest in the reading pose for `seconds` at 100 Hz into `pdr`.
template <class T>
void feed_rest(mfm::Pdr<T>& pdr, const mfm::Mat3<T>& C, double t0, double seconds, std::mt19937& gen) {
  std::normal_distribution<double> n_f(0.0, 0.02), n_w(0.0, 0.002);
  const mfm::Vec3<T> f = at_rest_f(C);
  for (int k = 0; k < int(seconds * 100); ++k) {
    mfm::ImuEpoch<T> e;
    e.t_s = T(t0 + k * 0.01);
    e.f_b_mps2 = f + mfm::Vec3<T>(T(n_f(gen)), T(n_f(gen)), T(n_f(gen)));
    e.w_b_radps = mfm::Vec3<T>(T(n_w(gen)), T(n_w(gen)), T(n_w(gen)));
    pdr.push(e);
  }
}

/// A still phone that, from t0 on, feels a one-period 3 Hz wave of specific force along gravity at
/// each of `bumps` (a step, or a step-like jolt of a handled phone); returns the forward updates
/// (and the steps, the first steps caught up, the distance from the start).
template <class T>
long forward_updates_of_bumps(const mfm::PdrParams<T>& params, const std::vector<double>& bumps, long* steps,
                              long* caught_up = nullptr, double* walked_m = nullptr) {
  mfm::Pdr<T> pdr(params);
  const mfm::Mat3<T> C = reading_pose<T>(0.3, 45 * kPiD / 180);
  std::mt19937 gen(11);
  feed_rest(pdr, C, 0.0, 5.0, gen);
  const mfm::Vec3<T> up_b = at_rest_f(C).normalized();
  for (int k = 500; k < int((bumps.back() + 2.0) * 100); ++k) {
    const double t = k * 0.01;
    double a = 0;
    for (double tb : bumps)
      if (t >= tb && t < tb + 1.0 / 3.0) a += 1.5 * std::sin(2 * kPiD * 3.0 * (t - tb));
    mfm::ImuEpoch<T> e;
    e.t_s = t;
    e.f_b_mps2 = at_rest_f(C) + up_b * T(a);
    pdr.push(e);
  }
  *steps = pdr.counters().steps;
  if (caught_up != nullptr) *caught_up = pdr.counters().caught_up_steps;
  if (walked_m != nullptr) *walked_m = double(pdr.position_n_m().template head<2>().norm());
  return pdr.counters().forward_updates;
}

// A standing walker handling the phone (intervals like those of IPIN T25 r01 at its 40 s stop,
// 2.05, 0.58, 0.37 and 1.02 s): step-like jolts, none of which says the walker goes anywhere; the old
// rule (any walking interval) took three of them as walking speeds. A regular gait of 10 steps:
// the speed from the third step on, the second's walk caught up; a doubled peak within it keeps
// the walk's speed.
TYPED_TEST(Pdr, JoltsOfAHandledPhoneGiveNoSpeedARegularGaitDoes) {
  using T = TypeParam;
  const std::vector<double> jolts = {8.0, 10.05, 10.63, 11.0, 12.02};
  std::vector<double> gait;
  for (int i = 0; i < 10; ++i) gait.push_back(8.0 + 0.6 * i);
  mfm::PdrParams<T> p;
  long steps = 0, caught_up = 0;
  double jolted_m = 0, walked_m = 0, walked_before_m = 0;
  EXPECT_EQ(forward_updates_of_bumps(p, jolts, &steps, &caught_up, &jolted_m), 0);
  EXPECT_EQ(steps, 5);
  EXPECT_EQ(caught_up, 0);
  EXPECT_EQ(forward_updates_of_bumps(p, gait, &steps, &caught_up, &walked_m), 8);
  EXPECT_EQ(steps, 10);
  EXPECT_EQ(caught_up, 1);  // the first walking interval, credited at the third step
  // A jolt in the middle of the gait, 0.35 s after its sixth step (the detector then misses the
  // seventh, 0.25 s later): the two odd intervals (0.35, 0.85 s) keep the walk's speed (without
  // that, 6 forward updates), the walk goes on.
  std::vector<double> doubled = gait;
  doubled.push_back(8.0 + 0.6 * 5 + 0.35);
  std::sort(doubled.begin(), doubled.end());
  double doubled_m = 0;
  EXPECT_EQ(forward_updates_of_bumps(p, doubled, &steps, &caught_up, &doubled_m), 8);
  EXPECT_EQ(steps, 10);
  p.step_length.cadence_ratio_max = T(0);
  double jolted_before_m = 0;
  EXPECT_EQ(forward_updates_of_bumps(p, jolts, &steps, &caught_up, &jolted_before_m), 3);
  EXPECT_EQ(forward_updates_of_bumps(p, gait, &steps, &caught_up, &walked_before_m), 9);
  EXPECT_EQ(caught_up, 0);
  // The jolts moved the old rule's walker; the gait's walk is the old rule's, caught up.
  std::printf("[ info     ] jolts %.2f m (any walking interval: %.2f m); gait %.2f m (%.2f m), with a doubled step %.2f m\n",
              jolted_m, jolted_before_m, walked_m, walked_before_m, doubled_m);
  EXPECT_GT(jolted_before_m, 1.0);
  EXPECT_LT(jolted_m, 0.3 * jolted_before_m);
  EXPECT_NEAR(walked_m, walked_before_m, 0.1 * walked_before_m);
  EXPECT_NEAR(doubled_m, walked_m, 0.1 * walked_m);
}

TYPED_TEST(Pdr, AlignsAPitchedPhoneAtRestAndStaysPut) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  const mfm::Mat3<T> C = reading_pose<T>(1.1, 50 * kPiD / 180);
  T psi_true = 0;
  ASSERT_TRUE(mfm::device_heading<T>(C, &psi_true));
  pdr.set_start(mfm::Vec3<T>(T(2), T(3), T(0)), psi_true, T(0.05));
  std::mt19937 gen(6);
  feed_rest(pdr, C, 0.0, 20.0, gen);
  ASSERT_TRUE(pdr.aligned());
  EXPECT_LT((pdr.position_n_m() - mfm::Vec3<T>(T(2), T(3), T(0))).norm(), T(0.05));
  T psi = 0;
  ASSERT_TRUE(pdr.heading_rad(&psi));
  // The heading is not observable at rest: the gyro noise (0.002 rad/s per sample) and the residual
  // of the bias estimate integrate to a few mrad over 20 s; float rounding of 2000 attitude steps
  // adds ~1e-2 rad.
  const double tol = std::is_same<T, float>::value ? 0.02 : 0.01;
  EXPECT_NEAR(double(mfm::wrap_pi(psi - psi_true)), 0.0, tol);
  // Tilt: the estimated up direction in b matches the accelerometer's.
  const mfm::Vec3<T> up_b = pdr.filter().nominal.ins.C_b_n.transpose() * mfm::Vec3<T>::UnitZ();
  EXPECT_GT(up_b.dot(at_rest_f(C).normalized()), T(std::cos(0.5 * kPiD / 180)));
  EXPECT_GT(pdr.counters().still_updates, 100);
  EXPECT_EQ(pdr.counters().steps, 0);
}

TYPED_TEST(Pdr, GapIsReportedNotIntegrated) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  const mfm::Mat3<T> C = reading_pose<T>(0.0, 40 * kPiD / 180);
  std::mt19937 gen(7);
  feed_rest(pdr, C, 0.0, 5.0, gen);
  ASSERT_TRUE(pdr.aligned());
  const T var_before = pdr.position_covariance_xy_m2().trace();
  mfm::ImuEpoch<T> e;
  e.t_s = T(6.0);  // 1 s after the last epoch
  e.f_b_mps2 = at_rest_f(C);
  EXPECT_EQ(pdr.push(e).status, mfm::PdrStatus::Gap);
  EXPECT_EQ(pdr.counters().gaps, 1);
  EXPECT_NEAR(pdr.counters().gap_time_s, 1.0, 0.02);
  EXPECT_GT(pdr.position_covariance_xy_m2().trace(), var_before);
  e.t_s = T(5.5);  // backwards
  EXPECT_EQ(pdr.push(e).status, mfm::PdrStatus::InvalidInput);
  e.t_s = T(6.01);
  e.f_b_mps2.x() = T(NAN);
  EXPECT_EQ(pdr.push(e).status, mfm::PdrStatus::InvalidInput);
  EXPECT_EQ(pdr.counters().invalid, 2);
}

TYPED_TEST(Pdr, SetHeadingTurnsTheStateAboutTheVertical) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  const mfm::Mat3<T> C = reading_pose<T>(0.3, 50 * kPiD / 180);
  std::mt19937 gen(8);
  feed_rest(pdr, C, 0.0, 3.0, gen);
  ASSERT_TRUE(pdr.aligned());
  ASSERT_TRUE(pdr.set_heading(T(-2.0), T(0.2)));
  T psi = 0, sigma = 0;
  ASSERT_TRUE(pdr.heading_rad(&psi));
  EXPECT_NEAR(double(mfm::wrap_pi(psi - T(-2.0))), 0.0, 1e-4);
  ASSERT_TRUE(pdr.heading_sigma_rad(&sigma));
  EXPECT_NEAR(double(sigma), 0.2, 0.02);
  pdr.set_position_xy(mfm::Vec2<T>(T(5), T(-1)), T(2));
  EXPECT_NEAR(double(pdr.position_n_m().x()), 5.0, 1e-6);
  EXPECT_NEAR(double(pdr.position_covariance_xy_m2()(0, 0)), 4.0, 1e-4);
}

/// Aligned at rest in a reading pose (pitch 50 deg), the position reset to the origin with sigma
/// 2 m (P_xy = 4 I): where the fix tests start.
template <class T>
void align_for_fixes(mfm::Pdr<T>& pdr) {
  const mfm::Mat3<T> C = reading_pose<T>(0.2, 50 * kPiD / 180);
  std::mt19937 gen(9);
  feed_rest(pdr, C, 0.0, 3.0, gen);
  pdr.set_position_xy(mfm::Vec2<T>(T(0), T(0)), T(2));
}

TYPED_TEST(Pdr, SetStepScaleStartsTheScaleOverUncorrelated) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  align_for_fixes(pdr);
  ASSERT_TRUE(pdr.aligned());
  pdr.set_step_scale(T(0.8), T(0.05));
  EXPECT_EQ(pdr.step_scale(), T(0.8));
  const auto& P = pdr.filter().P;
  EXPECT_NEAR(double(P(mfm::eskf::kScale, mfm::eskf::kScale)), 0.0025, 1e-9);
  for (int i = 0; i < mfm::eskf::kDim; ++i)
    if (i != mfm::eskf::kScale) {
      EXPECT_EQ(P(i, mfm::eskf::kScale), T(0)) << i;
      EXPECT_EQ(P(mfm::eskf::kScale, i), T(0)) << i;
    }
}

TYPED_TEST(Pdr, PositionFixPullsByTheCovariances) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  EXPECT_EQ(pdr.apply_position_fix(mfm::Vec2<T>::Zero(), Eigen::Matrix<T, 2, 2>::Identity()).status,
            mfm::EskfStatus::InvalidInput);  // not aligned yet
  align_for_fixes(pdr);
  ASSERT_TRUE(pdr.aligned());
  const Eigen::Matrix<T, 2, 2> R = Eigen::Matrix<T, 2, 2>::Identity();
  const auto r = pdr.apply_position_fix(mfm::Vec2<T>(T(1), T(-2)), R);
  ASSERT_EQ(r.status, mfm::EskfStatus::Ok);
  // Scalar case of the Kalman gain: 4 / (4 + 1) of the way to the fix.
  EXPECT_NEAR(double(pdr.position_n_m().x()), 0.8, 1e-3);
  EXPECT_NEAR(double(pdr.position_n_m().y()), -1.6, 1e-3);
  EXPECT_NEAR(double(pdr.position_covariance_xy_m2()(0, 0)), 0.8, 1e-3);
  // A fix 30 m away is refused by the gate and changes nothing.
  const mfm::Vec3<T> before = pdr.position_n_m();
  EXPECT_EQ(pdr.apply_position_fix(mfm::Vec2<T>(T(30), T(0)), R, T(13.82)).status, mfm::EskfStatus::Rejected);
  EXPECT_EQ(pdr.position_n_m(), before);
}

TYPED_TEST(Pdr, PoseFixTurnsTheHeadingAndGatesOnThePositionAlone) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  EXPECT_EQ(pdr.apply_pose_fix(mfm::Vec2<T>::Zero(), T(0), mfm::Mat3<T>::Identity()).status,
            mfm::EskfStatus::InvalidInput);  // not aligned yet
  align_for_fixes(pdr);
  ASSERT_TRUE(pdr.aligned());
  T psi0 = T(0), sigma0 = T(0);
  ASSERT_TRUE(pdr.heading_rad(&psi0));
  ASSERT_TRUE(pdr.set_heading(psi0, T(10 * kPiD / 180)));  // sigma 10 deg, uncorrelated
  ASSERT_TRUE(pdr.heading_sigma_rad(&sigma0));
  // Heading fix 5 deg to the left with sigma 10 deg: half way (scalar gain 1/2), sigma / sqrt 2.
  mfm::Mat3<T> R = mfm::Mat3<T>::Identity();
  R(2, 2) = T(std::pow(10 * kPiD / 180, 2));
  const auto r = pdr.apply_pose_fix(mfm::Vec2<T>(T(1), T(-2)), T(psi0 + T(5 * kPiD / 180)), R, T(13.82));
  ASSERT_EQ(r.status, mfm::EskfStatus::Ok);
  // The NIS returned is the position part's: prior 4 m^2 + fix 1 m^2 per axis, misclosure (1, -2).
  EXPECT_NEAR(double(r.nis), (1.0 + 4.0) / 5.0, 0.02);
  T psi1 = T(0), sigma1 = T(0);
  ASSERT_TRUE(pdr.heading_rad(&psi1));
  ASSERT_TRUE(pdr.heading_sigma_rad(&sigma1));
  EXPECT_NEAR(double(psi1 - psi0) * 180 / kPiD, 2.5, 0.05);
  EXPECT_NEAR(double(sigma1 / sigma0), 1 / std::sqrt(2.0), 0.01);
  EXPECT_NEAR(double(pdr.position_n_m().x()), 0.8, 1e-3);  // the position as apply_position_fix
  // The gate looks at the position: a heading 30 sigma off passes, a position 30 m off does not.
  const mfm::Vec3<T> before = pdr.position_n_m();
  EXPECT_EQ(pdr.apply_pose_fix(mfm::Vec2<T>(T(30), T(0)), psi1, R, T(13.82)).status, mfm::EskfStatus::Rejected);
  EXPECT_EQ(pdr.position_n_m(), before);
  mfm::Mat3<T> R_tight = R;
  R_tight(2, 2) = T(1e-6);
  const auto r_heading = pdr.apply_pose_fix(before.template head<2>(), T(psi1 + T(0.5)), R_tight, T(13.82));
  EXPECT_EQ(r_heading.status, mfm::EskfStatus::Ok);
  EXPECT_LT(double(r_heading.nis), 1.0);  // the heading's misclosure is not in it
}

// The optional pose gate (3 dof) refuses a heading the position gate lets through; the NIS it
// reports is the whole pose's: here the heading's alone, dpsi^2 / (sigma_filter^2 + sigma_fix^2).
TYPED_TEST(Pdr, PoseGateRefusesAHeadingThePositionGatePasses) {
  using T = TypeParam;
  mfm::Pdr<T> pdr;
  align_for_fixes(pdr);
  ASSERT_TRUE(pdr.aligned());
  T psi0 = T(0);
  ASSERT_TRUE(pdr.heading_rad(&psi0));
  const double sigma_filter = 10 * kPiD / 180, sigma_fix = 4 * kPiD / 180, dpsi = 1.0;
  ASSERT_TRUE(pdr.set_heading(psi0, T(sigma_filter)));
  mfm::Mat3<T> R = mfm::Mat3<T>::Identity();
  R(2, 2) = T(sigma_fix * sigma_fix);
  const mfm::Vec2<T> here = pdr.position_n_m().template head<2>();
  T pose_nis = T(-1);
  const auto refused = pdr.apply_pose_fix(here, T(psi0 + T(dpsi)), R, T(13.82), T(16.27), &pose_nis);
  EXPECT_EQ(refused.status, mfm::EskfStatus::Rejected);
  EXPECT_LT(double(refused.nis), 1e-6);  // the position part agrees
  const double expected = dpsi * dpsi / (sigma_filter * sigma_filter + sigma_fix * sigma_fix);
  EXPECT_NEAR(double(pose_nis), expected, 0.02 * expected);
  T psi = T(0);
  ASSERT_TRUE(pdr.heading_rad(&psi));
  EXPECT_EQ(psi, psi0);  // nothing changed
  // Without the pose gate the same fix is applied.
  const auto taken = pdr.apply_pose_fix(here, T(psi0 + T(dpsi)), R, T(13.82));
  EXPECT_EQ(taken.status, mfm::EskfStatus::Ok);
  ASSERT_TRUE(pdr.heading_rad(&psi));
  EXPECT_GT(double(psi - psi0), 0.5 * dpsi);
}

// The per-sample path (push of an epoch: prediction, detectors, updates) makes no heap allocation.
TYPED_TEST(Pdr, PerSamplePathIsAllocationFree) {
  using T = TypeParam;
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  mfm::Pdr<T> pdr;
  mfm::ImuSynchronizer<T> sync;
  const mfm::Mat3<T> C = reading_pose<T>(0.5, 50 * kPiD / 180);
  const mfm::Vec3<T> f0 = at_rest_f(C);
  long epochs = 0;
  const int allocations = mfm_test::eigen_allocations_in([&] {
    mfm::ImuEpoch<T> e;
    for (int k = 0; k < 3000; ++k) {  // 10 s still, then 20 s of a sinusoidal gait
      const double t = k * 0.01;
      const double a = t < 10 ? 0.0 : 1.5 * std::sin(2 * kPiD * 1.8 * t);
      sync.push_gyro(T(t), mfm::Vec3<T>(T(0), T(0), T(t < 10 ? 0.0 : 0.05)));
      if (k % 2 == 0) sync.push_acc(T(t), f0 * T(1 + a / kG));
      while (sync.pop(&e)) {
        pdr.push(e);
        ++epochs;
      }
    }
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(epochs, 2900);
  EXPECT_TRUE(pdr.aligned());
  EXPECT_GT(pdr.counters().steps, 25);
}

}  // namespace
