// Times are double seconds whatever the Scalar (imu_sync.hpp, still_detector.hpp,
// step_detector.hpp, rest_gyro_bias.hpp, pdr.hpp, mag_profile.hpp): a pipeline fed timestamps
// counted from boot, about 1e5 s (28 h) into the phone's uptime, behaves as one fed the same
// samples near t = 0, for float as for double. A float time at 1e5 s resolves only 7.8 ms, so
// before times were double a float pipeline saw epoch intervals of 7.8 or 15.6 ms for samples
// 9.7 ms apart, and profile times off by up to 4 ms.

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "mfm/imu_sync.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/pdr.hpp"
#include "mfm/step_detector.hpp"

namespace {

constexpr double kPiD = mfm::kPi<double>;
constexpr double kG = 9.80665;
constexpr double kNearZero_s = 0.0;
constexpr double kAfterBoot_s = 1e5 + 0.37;  // 27.8 h since boot

template <class T>
class TimeSinceBoot : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(TimeSinceBoot, Scalars);

/// What a run of the phone pipeline produced, its times relative to its first sample.
template <class T>
struct PipelineTrace {
  std::vector<double> epoch_t_rel;  ///< epoch time - t0 [s]
  std::vector<T> epoch_dt;          ///< interval since the previous epoch, as the filter sees it [s]
  std::vector<int> status, motion, step;
  std::vector<double> step_t_rel;   ///< StepDetector step epochs - t0 [s]
  std::vector<T> step_interval;     ///< StepDetector intervals [s]
  mfm::ImuSyncCounters sync;
  mfm::PdrCounters pdr;
  mfm::Vec3<T> p_end = mfm::Vec3<T>::Zero();
  T heading_end = T(0);
  double time_end_rel = 0;
};

/// 40 s of a phone in a reading pose: 5 s still, 20 s walking at 1.8 steps/s, 5 s still, 10 s
/// walking while turning. Gyroscope at 1 / 9.7 ms (103 Hz), accelerometer and magnetometer at
/// half that, starting at t0; the samples (noise included) do not depend on t0.
template <class T>
PipelineTrace<T> run_pipeline(double t0) {
  const double dt = 0.0097;
  const mfm::Mat3<T> C = (Eigen::AngleAxis<T>(T(0.4), mfm::Vec3<T>::UnitZ()) *
                          Eigen::AngleAxis<T>(T(50 * kPiD / 180), mfm::Vec3<T>::UnitX()))
                             .toRotationMatrix();
  const mfm::Vec3<T> f_rest = C.transpose() * mfm::Vec3<T>(T(0), T(0), T(kG));
  const mfm::Vec3<T> m_b = C.transpose() * mfm::Vec3<T>(T(0), T(20), T(-40));
  std::mt19937 gen(11);
  std::normal_distribution<double> noise(0.0, 0.02);

  mfm::ImuSynchronizer<T> sync;
  mfm::Pdr<T> pdr;
  pdr.set_start(mfm::Vec3<T>::Zero(), T(0.4), T(0.1));
  mfm::StepDetector<T> steps;
  PipelineTrace<T> out;
  double t_prev = 0;
  bool have_prev = false;
  mfm::ImuEpoch<T> e;
  for (int k = 0; k < int(40 / dt); ++k) {
    const double tau = k * dt, t = t0 + tau;
    const bool walking = (tau >= 5 && tau < 25) || tau >= 30;
    const double a = walking ? 1.5 * std::sin(2 * kPiD * 1.8 * tau) : 0.0;
    const double turn = tau >= 30 ? 0.1 : 0.0;
    sync.push_gyro(t, mfm::Vec3<T>(T(noise(gen) * 0.1), T(noise(gen) * 0.1), T(turn + noise(gen) * 0.1)));
    if (k % 2 == 0) {
      sync.push_acc(t, f_rest * T(1 + a / kG) + mfm::Vec3<T>(T(noise(gen)), T(noise(gen)), T(noise(gen))));
      pdr.push_magnetometer(t, m_b);
    }
    while (sync.pop(&e)) {
      const auto r = pdr.push(e);
      const auto ev = steps.push(e.t_s, e.f_b_mps2);
      out.epoch_t_rel.push_back(e.t_s - t0);
      out.epoch_dt.push_back(have_prev ? T(e.t_s - t_prev) : T(0));
      out.status.push_back(int(r.status));
      out.motion.push_back(int(r.motion));
      out.step.push_back(r.step ? 1 : 0);
      if (ev.step) {
        out.step_t_rel.push_back(ev.t_s - t0);
        out.step_interval.push_back(ev.interval_s);
      }
      t_prev = e.t_s;
      have_prev = true;
    }
  }
  out.sync = sync.counters();
  out.pdr = pdr.counters();
  out.p_end = pdr.position_n_m();
  pdr.heading_rad(&out.heading_end);
  out.time_end_rel = pdr.time_s() - t0;
  return out;
}

TYPED_TEST(TimeSinceBoot, ImuPipelineIsTheSameADayAfterBoot) {
  using T = TypeParam;
  const PipelineTrace<T> a = run_pipeline<T>(kNearZero_s), b = run_pipeline<T>(kAfterBoot_s);

  // The run near 0 is a walk: aligned, steps, still periods, no gap.
  EXPECT_EQ(a.sync.rejected, 0);
  EXPECT_GT(a.sync.epochs, 4000);
  EXPECT_GT(a.pdr.steps, 40);
  EXPECT_GT(a.pdr.forward_updates, 30);
  EXPECT_GT(a.pdr.still_updates, 20);
  EXPECT_EQ(a.pdr.gaps, 0);

  // A day after boot: the same epochs, intervals, motion states and steps. The intervals a double
  // pipeline sees differ by the rounding of the times (1.5e-11 s at 1e5 s); a float pipeline's
  // are the same floats (a float interval of 9.7 ms resolves 0.9 ns).
  const auto same_interval = [](T x, T y) { return std::abs(double(x) - double(y)) <= 1e-10; };
  EXPECT_EQ(b.sync.rejected, a.sync.rejected);
  EXPECT_EQ(b.sync.epochs, a.sync.epochs);
  EXPECT_EQ(b.sync.gyro_dropped, a.sync.gyro_dropped);
  ASSERT_EQ(b.epoch_t_rel.size(), a.epoch_t_rel.size());
  int dt_differ = 0, state_differ = 0, t_differ = 0;
  for (std::size_t i = 0; i < a.epoch_t_rel.size(); ++i) {
    dt_differ += same_interval(b.epoch_dt[i], a.epoch_dt[i]) ? 0 : 1;
    state_differ += (b.status[i] != a.status[i] || b.motion[i] != a.motion[i] || b.step[i] != a.step[i]) ? 1 : 0;
    t_differ += std::abs(b.epoch_t_rel[i] - a.epoch_t_rel[i]) > 1e-9 ? 1 : 0;
  }
  EXPECT_EQ(dt_differ, 0);
  EXPECT_EQ(state_differ, 0);
  EXPECT_EQ(t_differ, 0);
  ASSERT_EQ(b.step_t_rel.size(), a.step_t_rel.size());
  for (std::size_t i = 0; i < a.step_t_rel.size(); ++i) {
    EXPECT_NEAR(b.step_t_rel[i], a.step_t_rel[i], 1e-9);
    EXPECT_TRUE(same_interval(b.step_interval[i], a.step_interval[i])) << i;
  }
  EXPECT_EQ(b.pdr.steps, a.pdr.steps);
  EXPECT_EQ(b.pdr.forward_updates, a.pdr.forward_updates);
  EXPECT_EQ(b.pdr.still_updates, a.pdr.still_updates);
  EXPECT_EQ(b.pdr.rest_bias_updates, a.pdr.rest_bias_updates);
  EXPECT_EQ(b.pdr.moving_updates, a.pdr.moving_updates);
  EXPECT_EQ(b.pdr.gaps, a.pdr.gaps);
  EXPECT_LT(double((b.p_end - a.p_end).norm()), 1e-3);
  EXPECT_NEAR(double(mfm::wrap_pi(b.heading_end - a.heading_end)), 0.0, 1e-4);
  EXPECT_NEAR(b.time_end_rel, a.time_end_rel, 1e-9);
}

/// The profile of a 10 s straight walk at 1.2 m/s, magnetometer at 100 Hz from t0.
template <class T>
mfm::MagProfileBuffer<T> walk_profile(double t0) {
  mfm::MagProfileBuffer<T> buf;
  for (int k = 0; k < 1000; ++k) {
    const double tau = 0.01 * k, x = 1.2 * tau;
    const mfm::Vec3<T> m(T(20 + 2 * x), T(-35 - x), T(40));
    EXPECT_EQ(buf.push(t0 + tau, mfm::Vec2<T>(T(x), T(0)), mfm::Mat3<T>::Identity(), m), mfm::MagProfilePushStatus::Ok);
  }
  return buf;
}

TYPED_TEST(TimeSinceBoot, MagProfileTimesAreExactADayAfterBoot) {
  using T = TypeParam;
  const mfm::MagProfileBuffer<T> a = walk_profile<T>(kNearZero_s), b = walk_profile<T>(kAfterBoot_s);
  ASSERT_GT(a.point_count(), 30);
  ASSERT_EQ(b.point_count(), a.point_count());
  for (int i = 0; i < a.point_count(); ++i) {
    const auto &pa = a.point(i), &pb = b.point(i);
    EXPECT_EQ(pb.sample_count, pa.sample_count);
    EXPECT_NEAR(pb.t_begin_s - kAfterBoot_s, pa.t_begin_s - kNearZero_s, 1e-9);
    EXPECT_NEAR(pb.t_mid_s - kAfterBoot_s, pa.t_mid_s - kNearZero_s, 1e-9);
    EXPECT_NEAR(pb.t_end_s - kAfterBoot_s, pa.t_end_s - kNearZero_s, 1e-9);
  }
  EXPECT_NEAR(b.raw(b.raw_count() - 1).t_s - kAfterBoot_s, 9.99, 1e-9);
}

}  // namespace
