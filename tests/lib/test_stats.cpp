// Error statistics on hand-made cases with known answers.
#include <gtest/gtest.h>

#include <cmath>

#include "mfm/eval/stats.hpp"

namespace {

TEST(ErrorStats, HandMadeCase) {
  // |e| = 1..10: RMS = sqrt(385/10); type-7 quantiles: 0.68 -> 1 + 0.68*9 = 7.12, 0.95 -> 9.55.
  std::vector<double> e;
  for (int i = 1; i <= 10; ++i) e.push_back(i % 2 ? i : -i);
  const auto s = mfm::eval::error_stats(e);
  EXPECT_EQ(s.n, 10u);
  EXPECT_DOUBLE_EQ(s.rms, std::sqrt(38.5));
  EXPECT_DOUBLE_EQ(s.p68, 7.12);
  EXPECT_DOUBLE_EQ(s.p95, 9.55);
  EXPECT_DOUBLE_EQ(s.max, 10.0);
  EXPECT_DOUBLE_EQ(s.mean, -0.5);
}

TEST(ErrorStats, SingleValueAndEmpty) {
  const auto one = mfm::eval::error_stats({-2.0});
  EXPECT_EQ(one.p68, 2.0);
  EXPECT_EQ(one.rms, 2.0);
  const auto none = mfm::eval::error_stats({});
  EXPECT_EQ(none.n, 0u);
  EXPECT_EQ(none.rms, 0.0);
}

TEST(ErrorStats, EmpiricalCdfIsSortedAndEndsAtOne) {
  const auto cdf = mfm::eval::empirical_cdf({3.0, -1.0, 2.0, 2.0});
  ASSERT_EQ(cdf.size(), 4u);
  EXPECT_EQ(cdf[0].first, 1.0);
  EXPECT_EQ(cdf[0].second, 0.25);
  EXPECT_EQ(cdf[3].first, 3.0);
  EXPECT_EQ(cdf[3].second, 1.0);
}

}  // namespace
