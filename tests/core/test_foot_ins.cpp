// Foot-mounted INS core (include/mfm/foot_ins.hpp): the SHOE statistic on hand-computed windows,
// stance on still data and not in a synthetic swing, a still foot staying put, the gyro bias and
// heading held by the zero-angular-rate update, synthetic strides integrating to their length,
// gap handling and its covariance inflation, input checks, and the allocation-free per-sample
// path, for float and double.

// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "mfm/foot_ins.hpp"

namespace {

namespace ek = mfm::eskf;
constexpr double kG = mfm::kStandardGravity_mps2<double>;
constexpr double kRate = 200.0;
constexpr double kDt = 1.0 / kRate;
// Per-sample white noise of the simulator's foot IMU (sim/sensors.hpp foot_imu_spec() at 200 Hz).
constexpr double kGyroNoise = 0.004 * 3.141592653589793 / 180.0 * 14.142135623730951;  // ~ 1e-3 rad/s
constexpr double kAccNoise = 100e-6 * kG * 14.142135623730951;                        // ~ 0.014 m/s^2

template <class T>
class ShoeDetection : public ::testing::Test {};
template <class T>
class FootInsCore : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(ShoeDetection, Scalars);
TYPED_TEST_SUITE(FootInsCore, Scalars);

Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d rot_y(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }

/// One IMU sample and the truth it was made from (double), foot axes x toe, y left, z up.
struct Sample {
  double t = 0;
  Eigen::Vector3d f_b, w_b;  // measured
  Eigen::Vector3d p_n;       // true position
  Eigen::Matrix3d C_b_n;     // true attitude
  bool stance = false;       // true stance
};

/// Synthetic walking foot: stance (at rest) for `stance_s`, then a swing of `swing_s` that moves
/// the foot `stride_m` along `yaw` with a minimum-jerk profile, lifts it by 0.1 m and pitches it by
/// up to ~25 deg (toe down after push-off, heel down before strike), repeated `strides` times and
/// ended by a final stance. Angular rate and specific force are exact derivatives (five-point
/// differences of the smooth pose), plus white noise and constant biases if asked.
struct StrideWalk {
  double stance_s = 0.6, swing_s = 0.45, stride_m = 1.2, yaw = 0.5;
  int strides = 5;
  double gyro_noise = 0, acc_noise = 0;
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero(), acc_bias = Eigen::Vector3d::Zero();
  Eigen::Vector3d p0 = Eigen::Vector3d(2.0, -1.0, 0.06);

  double period() const { return stance_s + swing_s; }
  double duration() const { return strides * period() + stance_s; }
  static double smooth(double u) { return u * u * u * (10 + u * (-15 + 6 * u)); }
  static double bump(double u) { return 64 * std::pow(u * (1 - u), 3); }
  // Pose at t; `in_swing` tells whether t is inside a swing.
  void pose(double t, Eigen::Vector3d& p, Eigen::Matrix3d& C, bool* in_swing = nullptr) const {
    const int k = std::min(strides, static_cast<int>(std::floor(t / period())));
    const double r = t - k * period();
    const Eigen::Vector3d dir(std::cos(yaw), std::sin(yaw), 0);
    double along = k * stride_m, lift = 0, pitch = 0;
    const bool swing = k < strides && r > stance_s;
    if (swing) {
      const double u = (r - stance_s) / swing_s;
      along += stride_m * smooth(u);
      lift = 0.1 * bump(u);
      pitch = 25.0 * 3.141592653589793 / 180.0 * std::sin(2 * 3.141592653589793 * u) * bump(u);
    }
    if (in_swing) *in_swing = swing;
    p = p0 + along * dir + Eigen::Vector3d(0, 0, lift);
    C = rot_z(yaw) * rot_y(pitch);
  }
  std::vector<Sample> samples(unsigned seed = 1) const {
    std::mt19937 gen(seed);
    std::normal_distribution<double> n01(0, 1);
    const auto noise3 = [&](double s) { return Eigen::Vector3d(s * n01(gen), s * n01(gen), s * n01(gen)); };
    std::vector<Sample> out;
    const double h = 1e-4;
    for (int i = 0; i * kDt <= duration(); ++i) {
      const double t = i * kDt;
      Eigen::Vector3d p[5];
      Eigen::Matrix3d C[5];
      bool swing = false;
      for (int j = 0; j < 5; ++j) pose(t + (j - 2) * h, p[j], C[j], j == 2 ? &swing : nullptr);
      const Eigen::Vector3d a = (-p[0] + 16 * p[1] - 30 * p[2] + 16 * p[3] - p[4]) / (12 * h * h);
      const Eigen::Matrix3d Cdot = (C[0] - 8 * C[1] + 8 * C[3] - C[4]) / (12 * h);
      const Eigen::Matrix3d W = C[2].transpose() * Cdot;
      Eigen::Vector3d w(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
      Eigen::Vector3d f = C[2].transpose() * (a + Eigen::Vector3d(0, 0, kG));
      if (!swing) {  // exactly at rest in stance (the differences there are rounding only)
        w.setZero();
        f = C[2].transpose() * Eigen::Vector3d(0, 0, kG);
      }
      Sample s;
      s.t = t;
      s.f_b = f + acc_bias + noise3(acc_noise);
      s.w_b = w + gyro_bias + noise3(gyro_noise);
      s.p_n = p[2];
      s.C_b_n = C[2];
      s.stance = !swing;
      out.push_back(s);
    }
    return out;
  }
};

template <class T>
mfm::Vec3<T> v3(const Eigen::Vector3d& v) {
  return v.cast<T>();
}

template <class T>
mfm::FootIns<T> started_ins(const Sample& first, const mfm::FootInsParams<T>& params = mfm::FootInsParams<T>()) {
  mfm::FootIns<T> ins(params);
  EXPECT_TRUE(ins.initialise(first.t, v3<T>(first.p_n), mfm::Mat3<T>(first.C_b_n.cast<T>())));
  return ins;
}

double toe_yaw(const Eigen::Matrix3d& C) {
  double y = 0;
  EXPECT_TRUE(mfm::foot_toe_yaw<double>(C, &y));
  return y;
}

// --- SHOE ------------------------------------------------------------------------------------

// T = 1/W sum(|f_k - g f_bar/|f_bar||^2 / sigma_a^2 + |w_k|^2 / sigma_g^2) on windows small enough
// to do by hand, and no decision before the window has filled.
TYPED_TEST(ShoeDetection, StatisticMatchesTheGlrtByHand) {
  using T = TypeParam;
  mfm::ShoeParams<T> p;
  p.window = 2;
  p.sigma_a_mps2 = T(0.1);
  p.sigma_g_radps = T(0.01);
  p.gamma = T(1);
  p.gravity_mps2 = T(10);
  mfm::ShoeDetector<T, 4> d(p);
  ASSERT_TRUE(d.valid());
  // Window 1: f = (a, 0, 10), (-a, 0, 10): mean (0, 0, 10), residuals (+-a, 0, 0); w = (0.01, 0, 0), 0.
  const T a = T(0.05);
  EXPECT_FALSE(d.push(mfm::Vec3<T>(a, 0, 10), mfm::Vec3<T>(T(0.01), 0, 0)));
  EXPECT_EQ(d.statistic(), T(0));  // not full yet
  const bool stance = d.push(mfm::Vec3<T>(-a, 0, 10), mfm::Vec3<T>(0, 0, 0));
  const T expected = (T(2) * a * a / (T(0.1) * T(0.1)) + T(0.01) * T(0.01) / (T(0.01) * T(0.01))) / T(2);
  EXPECT_NEAR(d.statistic(), expected, T(1e-4) * expected);  // 0.25 + 0.5 = 0.75
  EXPECT_TRUE(stance);  // 0.75 < gamma = 1
  // Window 2 (ring buffer moved on): (-a, 0, 10), (0, 0, 12): mean (-a/2, 0, 11), u = 10 mean/|mean|.
  d.push(mfm::Vec3<T>(0, 0, 12), mfm::Vec3<T>(0, 0, T(0.02)));
  const Eigen::Vector3d m(-0.025, 0, 11), u = 10 * m / m.norm();
  const double e = ((Eigen::Vector3d(-0.05, 0, 10) - u).squaredNorm() / 0.01 +
                    (Eigen::Vector3d(0, 0, 12) - u).squaredNorm() / 0.01 + 0.0004 / 0.0001) /
                   2;
  EXPECT_NEAR(static_cast<double>(d.statistic()), e, 1e-4 * e);
  EXPECT_FALSE(d.stance());  // e ~ 202 > 1
  d.reset();
  EXPECT_EQ(d.samples(), 0);
  EXPECT_FALSE(d.push(mfm::Vec3<T>(0, 0, 10), mfm::Vec3<T>::Zero()));  // one sample again: not full
  // Invalid parameters never give stance.
  p.window = 5;  // > kMaxWindow = 4
  mfm::ShoeDetector<T, 4> bad(p);
  EXPECT_FALSE(bad.valid());
  for (int k = 0; k < 8; ++k) EXPECT_FALSE(bad.push(mfm::Vec3<T>(0, 0, 10), mfm::Vec3<T>::Zero()));
}

// With the default parameters: stance throughout a noisy still foot (tilted, with biases), and no
// stance anywhere in the swings of synthetic strides, while their stance phases are recognised
// after the window has filled.
TYPED_TEST(ShoeDetection, StanceOnStillDataAndNotInSwing) {
  using T = TypeParam;
  StrideWalk still;
  still.strides = 0;
  still.stance_s = 5.0;
  still.gyro_noise = kGyroNoise;
  still.acc_noise = kAccNoise;
  still.gyro_bias = Eigen::Vector3d(3e-4, -5e-4, 4e-4);
  still.acc_bias = Eigen::Vector3d(0.02, -0.02, 0.03);
  mfm::ShoeDetector<T> d;
  const int W = d.params().window;
  int k = 0, stance = 0;
  for (const Sample& s : still.samples(5)) {
    const bool st = d.push(v3<T>(s.f_b), v3<T>(s.w_b));
    if (++k >= W) stance += st;
    else EXPECT_FALSE(st);
  }
  EXPECT_EQ(stance, k - W + 1);

  StrideWalk walk;
  walk.gyro_noise = kGyroNoise;
  walk.acc_noise = kAccNoise;
  d.reset();
  int swing_samples = 0, swing_stance = 0, stance_samples = 0, stance_found = 0;
  const std::vector<Sample> samples = walk.samples(6);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const bool st = d.push(v3<T>(samples[i].f_b), v3<T>(samples[i].w_b));
    // Swing: every sample more than 20 ms from either end of it.
    const double r = std::fmod(samples[i].t, walk.period()) - walk.stance_s;
    if (!samples[i].stance && r > 0.02 && r < walk.swing_s - 0.02) {
      ++swing_samples;
      swing_stance += st;
    }
    // Stance: every sample whose whole window lies in the stance phase.
    bool window_still = i + 1 >= static_cast<std::size_t>(W);
    for (int j = 0; window_still && j < W; ++j) window_still = samples[i - static_cast<std::size_t>(j)].stance;
    if (window_still) {
      ++stance_samples;
      stance_found += st;
    }
  }
  EXPECT_GT(swing_samples, 5 * 70);
  EXPECT_EQ(swing_stance, 0);
  EXPECT_GT(stance_samples, 5 * 100);
  EXPECT_EQ(stance_found, stance_samples);
}

// --- Foot INS --------------------------------------------------------------------------------

// A still foot (pitched and turned, no noise, no bias) stays where it is: the zero-velocity
// updates hold it, the step-scale state stays at 1 with zero variance.
TYPED_TEST(FootInsCore, StillFootWithoutSensorErrorsStaysPut) {
  using T = TypeParam;
  const bool is_float = std::is_same<T, float>::value;
  StrideWalk still;
  still.strides = 0;
  still.stance_s = 30.0;
  still.yaw = 2.0;
  const std::vector<Sample> samples = still.samples();
  mfm::FootIns<T> ins = started_ins<T>(samples.front());
  const T sigma0 = std::sqrt(ins.position_covariance()(0, 0));
  for (const Sample& s : samples) {
    const mfm::FootInsStep<T> r = ins.push(s.t, v3<T>(s.w_b), v3<T>(s.f_b));
    ASSERT_EQ(r.status, mfm::FootInsStatus::Ok);
  }
  const double moved = (ins.position().template cast<double>() - samples.front().p_n).norm();
  EXPECT_LT(moved, is_float ? 1e-4 : 1e-9);
  EXPECT_LT(ins.velocity().norm(), is_float ? T(1e-4) : T(1e-9));
  EXPECT_LT((ins.C_b_n().template cast<double>() - samples.front().C_b_n).norm(), is_float ? 1e-5 : 1e-10);
  EXPECT_EQ(ins.stance_epochs(), static_cast<long>(samples.size()) - (ins.params().shoe.window - 1));
  EXPECT_EQ(ins.gaps(), 0);
  EXPECT_EQ(ins.filter().nominal.s, T(1));
  EXPECT_EQ(ins.filter().P(ek::kScale, ek::kScale), T(0));
  EXPECT_EQ(ins.filter().P.row(ek::kScale).cwiseAbs().maxCoeff(), T(0));
  // Zero-velocity updates do not observe position: its variance is not reduced, and grows only
  // by the slow random walk left by the velocity noise between updates (~ 4 mm in 30 s).
  const T grown = ins.position_covariance()(0, 0) - sigma0 * sigma0;
  EXPECT_GE(grown, T(0));
  EXPECT_LT(std::sqrt(grown), T(0.006));
  EXPECT_TRUE(ins.filter().P.allFinite());
}

// A still foot with gyro and accelerometer biases and white noise for 60 s: the zero-angular-rate
// update estimates the gyro bias (the vertical one included, which no zero-velocity update sees)
// and holds the heading; without it the heading drifts by the vertical bias times the time.
TYPED_TEST(FootInsCore, ZeroRateUpdateHoldsHeadingOfAStillFootWithBiases) {
  using T = TypeParam;
  StrideWalk still;
  still.strides = 0;
  still.stance_s = 60.0;
  still.gyro_noise = kGyroNoise;
  still.acc_noise = kAccNoise;
  still.gyro_bias = Eigen::Vector3d(3e-4, -2e-4, 5e-4);  // 0.03 deg/s vertical
  still.acc_bias = Eigen::Vector3d(0.02, -0.01, 0.02);
  const std::vector<Sample> samples = still.samples(7);
  for (const bool zaru : {true, false}) {
    mfm::FootInsParams<T> p;
    if (!zaru) p.zaru_sigma_radps = T(0);
    mfm::FootIns<T> ins = started_ins<T>(samples.front(), p);
    for (const Sample& s : samples) ins.push(s.t, v3<T>(s.w_b), v3<T>(s.f_b));
    const double dyaw = mfm::wrap_pi(toe_yaw(ins.C_b_n().template cast<double>()) - still.yaw);
    const double moved = (ins.position().template cast<double>() - samples.front().p_n).norm();
    EXPECT_LT(moved, 0.01) << "zaru " << zaru;
    if (zaru) {
      EXPECT_LT((ins.gyro_bias().template cast<double>() - still.gyro_bias).norm(), 5e-5);
      EXPECT_LT(std::abs(dyaw), 0.05 * mfm::kDegToRad<double>);
    } else {
      // The heading error of a still foot is the bias integrated (sign: estimate minus truth).
      EXPECT_NEAR(dyaw, still.gyro_bias.z() * (samples.back().t - samples.front().t), 2e-3);
    }
  }
}

// Five synthetic strides of 1.2 m (lift, pitch excursion), without sensor errors: the foot INS
// ends where the foot does, and with the foot IMU's white noise within a few centimetres.
TYPED_TEST(FootInsCore, SyntheticStridesIntegrateToTheirLength) {
  using T = TypeParam;
  for (const bool noisy : {false, true}) {
    StrideWalk walk;
    if (noisy) {
      walk.gyro_noise = kGyroNoise;
      walk.acc_noise = kAccNoise;
    }
    const std::vector<Sample> samples = walk.samples(11);
    mfm::FootIns<T> ins = started_ins<T>(samples.front());
    double max_err = 0;
    for (const Sample& s : samples) {
      ASSERT_EQ(ins.push(s.t, v3<T>(s.w_b), v3<T>(s.f_b)).status, mfm::FootInsStatus::Ok);
      max_err = std::max(max_err, (ins.position().template cast<double>() - s.p_n).norm());
    }
    const double walked = walk.strides * walk.stride_m;
    const double end_err = (ins.position().template cast<double>() - samples.back().p_n).norm();
    // Noise-free: the mechanisation's discretisation at 200 Hz and the stance boundaries only
    // (measured 3.5 mm after 6 m in float and double; 3.0 mm with noise).
    EXPECT_LT(end_err, noisy ? 0.03 : 0.006) << "noisy " << noisy;
    EXPECT_LT(max_err, noisy ? 0.05 : 0.02) << "noisy " << noisy;
    EXPECT_GT((ins.position().template cast<double>() - samples.front().p_n).norm(), walked - 0.05);
    EXPECT_LT(std::abs(mfm::wrap_pi(toe_yaw(ins.C_b_n().template cast<double>()) - walk.yaw)), 0.2 * mfm::kDegToRad<double>);
    EXPECT_GT(ins.stance_epochs(), 0);
  }
}

// A gap is not integrated across: counted, reported, the window restarts, and the covariance grows
// by exactly the documented inflation (velocity gap_speed^2, position (gap_speed dt)^2 per axis);
// repeated and backward times are gaps without inflation; non-finite samples are ignored.
TYPED_TEST(FootInsCore, GapsAreReportedCountedAndInflateTheCovariance) {
  using T = TypeParam;
  StrideWalk still;
  still.strides = 0;
  still.stance_s = 1.0;
  const std::vector<Sample> samples = still.samples();
  mfm::FootIns<T> ins = started_ins<T>(samples.front());
  EXPECT_EQ(ins.push(samples.front().t, v3<T>(samples.front().w_b), v3<T>(samples.front().f_b)).status,
            mfm::FootInsStatus::Ok);  // the first sample starts the integration
  for (std::size_t i = 1; i < samples.size(); ++i) ins.push(samples[i].t, v3<T>(samples[i].w_b), v3<T>(samples[i].f_b));
  ASSERT_EQ(ins.gaps(), 0);
  const Sample& s = samples.back();
  const mfm::Vec3<T> w = v3<T>(s.w_b), f = v3<T>(s.f_b);

  const mfm::ErrorMat<T> P0 = ins.filter().P;
  const mfm::Vec3<T> p0 = ins.position();
  const double gap = 0.2;
  mfm::FootInsStep<T> r = ins.push(s.t + gap, w, f);
  EXPECT_EQ(r.status, mfm::FootInsStatus::Gap);
  EXPECT_FALSE(r.stance);
  EXPECT_EQ(ins.gaps(), 1);
  EXPECT_EQ(ins.position(), p0);
  mfm::ErrorMat<T> expected = P0;
  const T vg = ins.params().gap_speed_mps, pg = vg * T(gap);
  for (int k = 0; k < 3; ++k) {
    expected(ek::kVel + k, ek::kVel + k) += vg * vg;
    expected(ek::kPos + k, ek::kPos + k) += pg * pg;
  }
  EXPECT_LT((ins.filter().P - expected).cwiseAbs().maxCoeff(), T(1e-6));
  EXPECT_NEAR(ins.position_covariance()(0, 0), P0(ek::kPos, ek::kPos) + T(0.09), T(1e-6));  // (1.5 m/s * 0.2 s)^2

  // The same time again, then a time going backwards: gaps, no inflation.
  const mfm::ErrorMat<T> P1 = ins.filter().P;
  EXPECT_EQ(ins.push(s.t + gap, w, f).status, mfm::FootInsStatus::Gap);
  EXPECT_EQ(ins.push(s.t + gap - 0.1, w, f).status, mfm::FootInsStatus::Gap);
  EXPECT_EQ(ins.gaps(), 3);
  EXPECT_EQ(ins.filter().P, P1);

  // Non-finite input: ignored, counted, nothing changed.
  const T nan = std::numeric_limits<T>::quiet_NaN();
  EXPECT_EQ(ins.push(s.t + gap, mfm::Vec3<T>(nan, 0, 0), f).status, mfm::FootInsStatus::InvalidInput);
  EXPECT_EQ(ins.push(std::numeric_limits<double>::infinity(), w, f).status, mfm::FootInsStatus::InvalidInput);
  EXPECT_EQ(ins.invalid_samples(), 2);
  EXPECT_EQ(ins.filter().P, P1);

  // Integration resumes from the sample after the gap. That sample started a new window, so
  // W - 2 further samples leave it short and the (W - 1)-th fills it: stance again.
  const int W = ins.params().shoe.window;
  double t = s.t + gap - 0.1;
  for (int k = 1; k < W - 1; ++k) {
    r = ins.push(t += kDt, w, f);
    EXPECT_EQ(r.status, mfm::FootInsStatus::Ok);
    EXPECT_FALSE(r.stance) << k;
  }
  r = ins.push(t += kDt, w, f);
  EXPECT_TRUE(r.stance);
  EXPECT_TRUE(r.zupt_applied);
  EXPECT_EQ(ins.gaps(), 3);
  // Just over max_gap_s is a gap, just under is not.
  EXPECT_EQ(ins.push(t + 0.049, w, f).status, mfm::FootInsStatus::Ok);
  EXPECT_EQ(ins.push(t + 0.049 + 0.051, w, f).status, mfm::FootInsStatus::Gap);
  EXPECT_EQ(ins.gaps(), 4);
}

TYPED_TEST(FootInsCore, RejectsUnusableParametersAndInitialState) {
  using T = TypeParam;
  const mfm::Vec3<T> p = mfm::Vec3<T>::Zero();
  const mfm::Mat3<T> I = mfm::Mat3<T>::Identity();
  mfm::FootIns<T> ins;
  EXPECT_EQ(ins.push(0.0, mfm::Vec3<T>::Zero(), mfm::Vec3<T>(0, 0, 9.8f)).status, mfm::FootInsStatus::NotInitialised);
  EXPECT_FALSE(ins.initialise(0.0, p, mfm::Mat3<T>(I * T(2))));           // not a rotation
  EXPECT_FALSE(ins.initialise(0.0, p, mfm::Mat3<T>(-I)));                // a reflection
  EXPECT_FALSE(ins.initialise(std::nan(""), p, I));
  EXPECT_FALSE(ins.initialise(0.0, mfm::Vec3<T>(0, std::numeric_limits<T>::infinity(), 0), I));
  mfm::FootInsInitialSigmas<T> sig;
  sig.heading_rad = T(-1);
  EXPECT_FALSE(ins.initialise(0.0, p, I, sig));
  EXPECT_FALSE(ins.initialised());
  EXPECT_TRUE(ins.initialise(0.0, p, I));

  const auto rejects = [&](auto change) {
    mfm::FootInsParams<T> params;
    change(params);
    mfm::FootIns<T> f(params);
    return !f.params_valid() && !f.initialise(0.0, p, I);
  };
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.shoe.window = 0; }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.shoe.window = 33; }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.shoe.gamma = T(0); }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.zupt_sigma_mps = T(0); }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.zaru_sigma_radps = T(-1); }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.max_gap_s = 0; }));
  EXPECT_TRUE(rejects([](mfm::FootInsParams<T>& q) { q.noise.scale_rw_per_sqrts = T(1e-3); }));
}

TYPED_TEST(FootInsCore, AttitudeAtRestLevelsAndSetsTheToeYaw) {
  using T = TypeParam;
  const T tol = std::is_same<T, float>::value ? T(1e-5) : T(1e-12);
  for (const double yaw : {0.0, 1.0, -2.5, 3.1})
    for (const double pitch : {0.0, 0.2, -0.3}) {
      const Eigen::Matrix3d C_true = rot_z(yaw) * rot_y(pitch) * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX());
      const mfm::Vec3<T> f_b = (C_true.transpose() * Eigen::Vector3d(0, 0, kG)).cast<T>();
      mfm::Mat3<T> C;
      T yaw_got = 0;
      ASSERT_TRUE(mfm::foot_attitude_at_rest<T>(f_b, T(toe_yaw(C_true)), &C));
      ASSERT_TRUE(mfm::foot_toe_yaw(C, &yaw_got));
      EXPECT_NEAR(mfm::wrap_pi(static_cast<double>(yaw_got) - toe_yaw(C_true)), 0.0, 10 * tol);
      EXPECT_LT((C.template cast<double>() - C_true).norm(), 10 * static_cast<double>(tol)) << yaw << " " << pitch;
    }
  mfm::Mat3<T> C = mfm::Mat3<T>::Identity();
  EXPECT_FALSE(mfm::foot_attitude_at_rest<T>(mfm::Vec3<T>::Zero(), T(0), &C));
  EXPECT_FALSE(mfm::foot_attitude_at_rest<T>(mfm::Vec3<T>(T(9.8), 0, 0), T(0), &C));  // toe straight up
  EXPECT_EQ(C, (mfm::Mat3<T>::Identity()));
}

// The per-sample path (prediction, SHOE, zero-velocity and zero-rate update, injection, a gap,
// an invalid sample) makes no heap allocation.
TYPED_TEST(FootInsCore, PushIsAllocationFree) {
  using T = TypeParam;
  StrideWalk walk;
  walk.strides = 2;
  walk.gyro_noise = kGyroNoise;
  walk.acc_noise = kAccNoise;
  const std::vector<Sample> samples = walk.samples(3);
  std::vector<mfm::Vec3<T>> w, f;
  for (const Sample& s : samples) {
    w.push_back(v3<T>(s.w_b));
    f.push_back(v3<T>(s.f_b));
  }
  mfm::FootIns<T> ins = started_ins<T>(samples.front());
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live()) << "allocation guard is not armed";
  long stance = 0, ok = 0;
  const int allocations = mfm_test::eigen_allocations_in([&] {
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const double t = samples[i].t + (i >= samples.size() / 2 ? 0.1 : 0.0);  // one gap in the middle
      const mfm::FootInsStep<T> r = ins.push(t, w[i], f[i]);
      stance += r.zupt_applied;
      ok += r.status == mfm::FootInsStatus::Ok;
    }
    ins.push(samples.back().t + 1.0, mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN()), f.back());
    const mfm::Mat3<T> Pp = ins.position_covariance();
    (void)Pp;
  });
  EXPECT_EQ(allocations, 0) << "FootIns::push allocated";
  EXPECT_GT(stance, 100);
  EXPECT_EQ(ins.gaps(), 1);
  EXPECT_EQ(ok, static_cast<long>(samples.size()) - 1);
  EXPECT_EQ(ins.invalid_samples(), 1);
}

}  // namespace
