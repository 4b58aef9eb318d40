// The magnetometer's plausibility (mag_sanity.hpp): a working sensor on a turning phone is
// plausible; zeros, Gauss read as uT and a frozen reading while the phone turns are not; a phone
// lying still is not "stuck"; a bad verdict clears after two good blocks.
#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <cmath>
#include <random>

#include "mfm/mag_sanity.hpp"

namespace {

template <class T>
class MagSanityTest : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(MagSanityTest, Scalars);

/// Feeds `seconds` of a 50 Hz magnetometer on a phone turning at `rate_radps` about z (the Earth's
/// field of 48 uT turning in the body frame, 0.3 uT noise), times from t0. `reading` may replace
/// the sample (a fault); the gyro's rotation goes in at the same rate.
template <class T, class Reading>
void feed(mfm::MagSanity<T>& s, double t0, double seconds, double rate_radps, Reading reading, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 0.3);
  const double dt = 0.02;
  for (int i = 0; i < static_cast<int>(seconds / dt); ++i) {
    const double t = t0 + i * dt, a = rate_radps * t;
    const mfm::Vec3<T> m(T(20 * std::cos(a) + noise(rng)), T(-20 * std::sin(a) + noise(rng)), T(-43.6 + noise(rng)));
    s.push_rotation(T(std::abs(rate_radps) * dt));
    s.push_mag(t, reading(m));
  }
}

TYPED_TEST(MagSanityTest, AWorkingSensorIsPlausible) {
  using T = TypeParam;
  std::mt19937 rng(1);
  mfm::MagSanity<T> s;
  EXPECT_EQ(s.verdict(), mfm::MagVerdict::Unknown);
  feed(s, 0.0, 20.0, 0.5, [](const mfm::Vec3<T>& m) { return m; }, rng);
  EXPECT_EQ(s.verdict(), mfm::MagVerdict::Plausible);
  EXPECT_EQ(s.first_bad(), mfm::MagVerdict::Unknown);
  EXPECT_NEAR(double(s.last_median_uT()), 48.0, 1.0);
  // A phone lying still, whose reading hardly moves, is not stuck.
  mfm::MagSanity<T> still;
  feed(still, 0.0, 20.0, 0.0, [](const mfm::Vec3<T>& m) { return mfm::Vec3<T>(m.array().round()); }, rng);
  EXPECT_EQ(still.verdict(), mfm::MagVerdict::Plausible);
}

TYPED_TEST(MagSanityTest, DeadOtherUnitsAndStuckAreImplausible) {
  using T = TypeParam;
  std::mt19937 rng(2);
  {
    mfm::MagSanity<T> s;  // zeros: bad after 5 samples, before the block ends
    feed(s, 0.0, 0.2, 0.5, [](const mfm::Vec3<T>&) { return mfm::Vec3<T>::Zero(); }, rng);
    EXPECT_EQ(s.verdict(), mfm::MagVerdict::Magnitude);
    EXPECT_NEAR(s.first_bad_s(), 0.08, 1e-9);
  }
  for (double k : {0.01, 10.0}) {  // Gauss or milligauss read as uT: 0.48 or 480 uT
    mfm::MagSanity<T> s;
    feed(s, 0.0, 10.0, 0.5, [k](const mfm::Vec3<T>& m) { return mfm::Vec3<T>(m * T(k)); }, rng);
    EXPECT_EQ(s.verdict(), mfm::MagVerdict::Magnitude) << k;
  }
  {
    mfm::MagSanity<T> s;  // frozen at one reading while the phone turns
    const mfm::Vec3<T> frozen(T(12.5), T(-30.25), T(-40));
    feed(s, 0.0, 10.0, 0.5, [frozen](const mfm::Vec3<T>&) { return frozen; }, rng);
    EXPECT_EQ(s.verdict(), mfm::MagVerdict::Stuck);
    EXPECT_GE(s.bad_blocks(), 3);
  }
}

TYPED_TEST(MagSanityTest, ABadVerdictClearsAfterTwoGoodBlocks) {
  using T = TypeParam;
  std::mt19937 rng(3);
  mfm::MagSanity<T> s;
  auto good = [](const mfm::Vec3<T>& m) { return m; };
  feed(s, 0.0, 10.0, 0.5, good, rng);
  feed(s, 10.0, 5.0, 0.5, [](const mfm::Vec3<T>&) { return mfm::Vec3<T>::Zero(); }, rng);
  EXPECT_TRUE(s.bad());
  EXPECT_NEAR(s.first_bad_s(), 10.08, 1e-6);
  feed(s, 15.0, 3.0, 0.5, good, rng);  // the block with zeros in it, one good block: still bad
  EXPECT_TRUE(s.bad());
  feed(s, 18.0, 6.0, 0.5, good, rng);
  EXPECT_FALSE(s.bad());
  EXPECT_EQ(s.verdict(), mfm::MagVerdict::Plausible);
  EXPECT_EQ(s.first_bad(), mfm::MagVerdict::Magnitude);  // remembered
}

}  // namespace
