// Observed magnetic profile core (include/mfm/mag_profile.hpp, Eq. 17): binning of raw samples
// along the walked (path, not straight-line) distance with mean position and field and the
// attitude of the sample nearest the bin's middle, standing still adds samples but no points, the
// rolling window drops the oldest points, position jumps skip empty bins, refused non-finite and
// out-of-order samples, reset, no allocation; for float and double.

// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <cmath>
#include <limits>

#include "mfm/frames.hpp"
#include "mfm/mag_profile.hpp"

namespace {

using mfm::MagProfilePushStatus;

template <class T>
class MagProfile : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(MagProfile, Scalars);

/// A field linear in x so that the mean over a bin is the field at the bin's mean position [uT].
template <class T>
mfm::Vec3<T> linear_field(T x) {
  return mfm::Vec3<T>(T(20) + T(2) * x, T(-35) - x, T(40) + T(0.5) * x);
}

/// Attitude whose yaw encodes the sample number (so the kept sample can be identified).
template <class T>
mfm::Mat3<T> attitude_of_sample(int k) {
  return mfm::rotation_about_up<T>(T(1e-3) * T(k));
}
template <class T>
int sample_of_attitude(const mfm::Mat3<T>& C) {
  return static_cast<int>(std::lround(std::atan2(double(C(1, 0)), double(C(0, 0))) / 1e-3));
}

TYPED_TEST(MagProfile, BinsSamplesByWalkedDistance) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 16, 64> buf;  // 0.3 m bins, 13 m window
  const double v = 1.0, dt = 0.01;       // 1 cm per sample
  const int n = 305;                     // 3.04 m walked
  for (int k = 0; k < n; ++k) {
    const T x = T(5 + v * dt * k);
    ASSERT_EQ(buf.push(T(100 + dt * k), mfm::Vec2<T>(x, T(-2)), attitude_of_sample<T>(k), linear_field<T>(x)),
              MagProfilePushStatus::Ok);
  }
  ASSERT_EQ(buf.point_count(), 10);
  EXPECT_FALSE(buf.full());
  EXPECT_TRUE(buf.ready());  // min_points 10
  EXPECT_NEAR(double(buf.walked_length_m()), 3.04, 1e-3);
  EXPECT_NEAR(double(buf.window_length_m()), 3.0, 1e-5);
  EXPECT_GT(buf.open_bin_samples(), 0);
  int total = buf.open_bin_samples();
  for (int i = 0; i < buf.point_count(); ++i) {
    const auto& p = buf.point(i);
    total += p.sample_count;
    EXPECT_NEAR(p.sample_count, 30, 1) << i;
    // Mean position: the middle of the bin (within one sample), and the mean field is the field there.
    const double mid_x = 5 + 0.3 * i + 0.5 * 0.01 * (p.sample_count - 1);
    EXPECT_NEAR(double(p.p_xy_m.x()), mid_x, 0.011) << i;
    EXPECT_NEAR(double(p.p_xy_m.y()), -2.0, 1e-5);
    EXPECT_LT((p.m_b_uT - linear_field<T>(p.p_xy_m.x())).norm(), T(2e-4)) << i;
    // The attitude is that of one sample, the one nearest the bin's middle in walked distance.
    const int kept = sample_of_attitude(p.C_b_n);
    EXPECT_NEAR(kept * 0.01, 0.3 * i + 0.15, 0.011) << i;
    EXPECT_NEAR(double(p.t_mid_s), 100 + dt * kept, 1e-3);
    EXPECT_LE(p.t_begin_s, p.t_mid_s);
    EXPECT_LE(p.t_mid_s, p.t_end_s);
    EXPECT_NEAR(double(p.t_end_s - p.t_begin_s), dt * (p.sample_count - 1), 1e-3);
    if (i > 0) {
      EXPECT_GT(p.t_begin_s, buf.point(i - 1).t_end_s);
    }
  }
  EXPECT_EQ(total, n);  // every sample in exactly one bin
  EXPECT_EQ(buf.counters().samples_accepted, n);
  EXPECT_EQ(buf.counters().points_completed, 10);
  EXPECT_EQ(buf.counters().empty_bins_skipped, 0);
  // The raw ring keeps the last 16 accepted samples, oldest first.
  ASSERT_EQ(buf.raw_count(), 16);
  EXPECT_NEAR(double(buf.raw(0).t_s), 100 + dt * (n - 16), 1e-3);
  EXPECT_NEAR(double(buf.raw(15).walked_m), 3.04, 1e-3);
}

TYPED_TEST(MagProfile, DistanceIsAlongThePathNotTheDisplacement) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 0, 64> buf;
  const int n = 2000;  // once round a circle of radius 1 m
  for (int k = 0; k <= n; ++k) {
    const double a = 2 * mfm::kPi<double> * k / n;
    buf.push(T(0.01 * k), mfm::Vec2<T>(T(std::cos(a)), T(std::sin(a))), mfm::Mat3<T>::Identity(), linear_field<T>(T(0)));
  }
  EXPECT_NEAR(double(buf.walked_length_m()), 2 * mfm::kPi<double>, 1e-3);
  EXPECT_EQ(buf.point_count(), 20);  // floor(6.283 / 0.3)
  EXPECT_EQ(buf.raw_count(), 0);
}

TYPED_TEST(MagProfile, StandingStillAddsSamplesButNoPoints) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 8, 64> buf;
  int k = 0;
  auto push_at = [&](double x) {
    return buf.push(T(0.01 * k), mfm::Vec2<T>(T(x), T(0)), attitude_of_sample<T>(k), linear_field<T>(T(x)));
  };
  for (; k < 100; ++k) push_at(0.01 * k);  // 0.99 m: 3 points, the 4th bin open
  ASSERT_EQ(buf.point_count(), 3);
  const int open_before = buf.open_bin_samples();
  const double x_stand = 0.99;
  for (int s = 0; s < 500; ++s, ++k) ASSERT_EQ(push_at(x_stand), MagProfilePushStatus::Ok);
  EXPECT_EQ(buf.point_count(), 3);
  EXPECT_EQ(buf.open_bin_samples(), open_before + 500);
  EXPECT_NEAR(double(buf.walked_length_m()), 0.99, 1e-4);
  // Walking on closes the bin: it holds the whole stand, and its mean position is near the stand.
  for (int s = 1; s <= 30; ++s, ++k) push_at(x_stand + 0.01 * s);
  ASSERT_EQ(buf.point_count(), 4);
  const auto& p = buf.point(3);
  EXPECT_GT(p.sample_count, 500);
  EXPECT_NEAR(double(p.p_xy_m.x()), x_stand, 0.01);
  EXPECT_NEAR(double(p.t_end_s - p.t_begin_s), 0.01 * (p.sample_count - 1), 1e-3);
}

TYPED_TEST(MagProfile, RollingWindowDropsTheOldestPoints) {
  using T = TypeParam;
  mfm::MagProfileParams<T> params;
  params.length_m = T(3);  // 10 points of 0.3 m
  mfm::MagProfileBuffer<T, 0, 64> buf(params);
  EXPECT_EQ(buf.window_points(), 10);
  const int n = 611;  // 6.1 m: 20 complete bins
  for (int k = 0; k < n; ++k) {
    const T x = T(0.01 * k);
    buf.push(T(0.01 * k), mfm::Vec2<T>(x, T(1)), mfm::Mat3<T>::Identity(), linear_field<T>(x));
    if (k == 250) {
      EXPECT_FALSE(buf.full());
    }
  }
  ASSERT_EQ(buf.point_count(), 10);
  EXPECT_TRUE(buf.full());
  const auto completed = buf.counters().points_completed;
  EXPECT_EQ(completed, 20);
  EXPECT_EQ(buf.counters().points_dropped, completed - 10);
  for (int i = 0; i < 10; ++i) {
    // Point i of the window is bin (completed - 10 + i) of the walk, oldest first.
    const double mid_x = 0.3 * double(completed - 10 + i) + 0.145;
    EXPECT_NEAR(double(buf.point(i).p_xy_m.x()), mid_x, 0.011) << i;
  }
  // The window's length in points: ceil(length / spacing), capped by the capacity.
  mfm::MagProfileParams<T> dflt;
  EXPECT_EQ(dflt.window_points(64), 44);  // 13 m / 0.3 m = 43.3
  EXPECT_EQ(dflt.window_points(16), 16);
  params.length_m = T(12);
  EXPECT_EQ(params.window_points(64), 40);  // exactly 40 spacings, not 41
  mfm::MagProfileBuffer<T, 0, 16> small;
  EXPECT_EQ(small.window_points(), 16);
}

TYPED_TEST(MagProfile, APositionJumpSkipsEmptyBins) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 0, 64> buf;
  int k = 0;
  auto push_at = [&](double x) {
    buf.push(T(0.01 * k), mfm::Vec2<T>(T(x), T(0)), mfm::Mat3<T>::Identity(), linear_field<T>(T(x)));
    ++k;
  };
  for (int i = 0; i < 15; ++i) push_at(0.01 * i);  // 0.14 m into bin 0
  push_at(1.15);                                    // jump to 1.15 m: bin 3 (bins 1, 2 empty)
  EXPECT_EQ(buf.point_count(), 1);
  EXPECT_EQ(buf.counters().empty_bins_skipped, 2);
  EXPECT_NEAR(double(buf.open_bin_length_m()), 0.25, 1e-4);
  for (int i = 1; i <= 10; ++i) push_at(1.15 + 0.01 * i);  // crosses into bin 4
  ASSERT_EQ(buf.point_count(), 2);
  EXPECT_NEAR(double(buf.point(0).p_xy_m.x()), 0.07, 1e-4);
  // Samples at 1.15 .. 1.19 m (1.20 m, right on the boundary, may fall either side).
  EXPECT_NEAR(double(buf.point(1).p_xy_m.x()), 1.17, 0.006);
}

TYPED_TEST(MagProfile, NonFiniteAndOutOfOrderSamplesAreRefusedAndCounted) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 8, 64> buf;
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  const mfm::Mat3<T> I = mfm::Mat3<T>::Identity();
  const mfm::Vec3<T> m = linear_field<T>(T(0));
  for (int k = 0; k < 40; ++k) buf.push(T(0.01 * k), mfm::Vec2<T>(T(0.01 * k), T(0)), I, m);
  const int points = buf.point_count(), open = buf.open_bin_samples(), raw = buf.raw_count();
  const T walked = buf.walked_length_m();
  mfm::Mat3<T> C_bad = I;
  C_bad(2, 1) = inf;
  EXPECT_EQ(buf.push(nan, mfm::Vec2<T>(T(0.5), T(0)), I, m), MagProfilePushStatus::NonFinite);
  EXPECT_EQ(buf.push(T(1), mfm::Vec2<T>(nan, T(0)), I, m), MagProfilePushStatus::NonFinite);
  EXPECT_EQ(buf.push(T(1), mfm::Vec2<T>(T(0.5), inf), I, m), MagProfilePushStatus::NonFinite);
  EXPECT_EQ(buf.push(T(1), mfm::Vec2<T>(T(0.5), T(0)), C_bad, m), MagProfilePushStatus::NonFinite);
  EXPECT_EQ(buf.push(T(1), mfm::Vec2<T>(T(0.5), T(0)), I, mfm::Vec3<T>(T(1), nan, T(0))),
            MagProfilePushStatus::NonFinite);
  EXPECT_EQ(buf.push(T(0.1), mfm::Vec2<T>(T(0.5), T(0)), I, m), MagProfilePushStatus::TimeWentBack);
  EXPECT_EQ(buf.counters().refused_non_finite, 5);
  EXPECT_EQ(buf.counters().refused_time, 1);
  EXPECT_EQ(buf.counters().samples_accepted, 40);
  // Nothing changed.
  EXPECT_EQ(buf.point_count(), points);
  EXPECT_EQ(buf.open_bin_samples(), open);
  EXPECT_EQ(buf.raw_count(), raw);
  EXPECT_EQ(buf.walked_length_m(), walked);
  for (int i = 0; i < buf.point_count(); ++i) EXPECT_TRUE(buf.point(i).m_b_uT.allFinite());
  // A sample at the same time as the last is accepted.
  EXPECT_EQ(buf.push(T(0.01 * 39), mfm::Vec2<T>(T(0.4), T(0)), I, m), MagProfilePushStatus::Ok);
  // Invalid parameters refuse everything.
  mfm::MagProfileParams<T> bad;
  bad.spacing_m = T(0);
  EXPECT_FALSE(bad.is_valid());
  mfm::MagProfileBuffer<T, 8, 64> refusing(bad);
  EXPECT_EQ(refusing.push(T(0), mfm::Vec2<T>::Zero(), I, m), MagProfilePushStatus::InvalidParams);
  EXPECT_EQ(refusing.counters().refused_params, 1);
}

TYPED_TEST(MagProfile, ResetForgetsEverything) {
  using T = TypeParam;
  mfm::MagProfileBuffer<T, 8, 64> buf;
  for (int k = 0; k < 200; ++k)
    buf.push(T(0.01 * k), mfm::Vec2<T>(T(0.01 * k), T(0)), mfm::Mat3<T>::Identity(), linear_field<T>(T(0)));
  ASSERT_GT(buf.point_count(), 0);
  buf.reset();
  EXPECT_EQ(buf.point_count(), 0);
  EXPECT_EQ(buf.open_bin_samples(), 0);
  EXPECT_EQ(buf.raw_count(), 0);
  EXPECT_EQ(buf.walked_length_m(), T(0));
  EXPECT_EQ(buf.counters().samples_accepted, 0);
  // After a reset the first sample starts a new walk: a far position is no jump.
  buf.push(T(0), mfm::Vec2<T>(T(50), T(50)), mfm::Mat3<T>::Identity(), linear_field<T>(T(0)));
  EXPECT_EQ(buf.walked_length_m(), T(0));
  EXPECT_EQ(buf.open_bin_samples(), 1);
}

TYPED_TEST(MagProfile, PushIsAllocationFree) {
  using T = TypeParam;
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  mfm::MagProfileParams<T> params;
  params.length_m = T(3);
  mfm::MagProfileBuffer<T, 32, 64> buf(params);
  const int allocations = mfm_test::eigen_allocations_in([&] {
    for (int k = 0; k < 2000; ++k) {
      const T x = T(0.01 * k);
      buf.push(T(0.01 * k), mfm::Vec2<T>(x, T(0)), attitude_of_sample<T>(k), linear_field<T>(x));
    }
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(buf.full());
}

}  // namespace
