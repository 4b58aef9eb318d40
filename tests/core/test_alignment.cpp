// Initial alignment at rest: roll/pitch from the accelerometer, heading as asked.
#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <random>

#include "mfm/alignment.hpp"

namespace {

template <class T>
class Alignment : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(Alignment, Scalars);

TYPED_TEST(Alignment, RecoversAttitudeOfPhonesAtRestFromFlatToUpright) {
  using T = TypeParam;
  const T tol = std::is_same<T, float>::value ? T(1e-4) : T(1e-10);
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> pitch(-30.0, 89.0), roll(-30.0, 30.0), yaw(-180.0, 180.0);
  for (int k = 0; k < 200; ++k) {
    const T d = mfm::kDegToRad<T>;
    // A true attitude: heading, then pitch up about device x, then roll about device y.
    const mfm::Mat3<T> C_true = mfm::so3_exp<T>(mfm::Vec3<T>(0, 0, T(yaw(gen)) * d)) *
                                mfm::so3_exp<T>(mfm::Vec3<T>(T(pitch(gen)) * d, 0, 0)) *
                                mfm::so3_exp<T>(mfm::Vec3<T>(0, T(roll(gen)) * d, 0));
    const mfm::Vec3<T> f_b = C_true.transpose() * mfm::Vec3<T>(0, 0, mfm::kStandardGravity_mps2<T>);
    T psi_true = 0;
    ASSERT_TRUE(mfm::device_heading(C_true, &psi_true));
    mfm::Mat3<T> C;
    ASSERT_TRUE(mfm::align_at_rest(f_b, psi_true, &C));
    EXPECT_LT((C - C_true).norm(), 10 * tol) << k;
  }
}

TYPED_TEST(Alignment, RejectsUnusableInput) {
  using T = TypeParam;
  mfm::Mat3<T> C = mfm::Mat3<T>::Identity();
  EXPECT_FALSE(mfm::align_at_rest(mfm::Vec3<T>(mfm::Vec3<T>::Zero()), T(0), &C));
  EXPECT_FALSE(mfm::align_at_rest(mfm::Vec3<T>(0, 0, std::numeric_limits<T>::quiet_NaN()), T(0), &C));
  EXPECT_EQ(C, (mfm::Mat3<T>::Identity()));
}

// The first AHRS record of IPIN trial 01 (pitch 49.98 deg, roll 11.58 deg) with its ACCE sample:
// the accelerometer alone gives the same pitch within the reading's noise (the phone was moving a
// little), and the reading pose's gravity reaction lies along +y and +z.
TYPED_TEST(Alignment, ReadingPoseOfARealLog) {
  using T = TypeParam;
  mfm::Mat3<T> C;
  ASSERT_TRUE(mfm::align_at_rest(mfm::Vec3<T>(T(-1.01514), T(8.26000), T(6.21535)), T(0), &C));
  const mfm::Vec3<T> top_n = C * mfm::Vec3<T>::UnitY();
  const T pitch_deg = std::asin(top_n.z()) * mfm::kRadToDeg<T>;
  EXPECT_NEAR(pitch_deg, T(53), T(4));
}

}  // namespace
