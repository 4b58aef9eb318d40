// Time lookups in time-ordered series (io/time_series.hpp).
#include <gtest/gtest.h>

#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/io/time_series.hpp"

namespace {

std::vector<mfm::io::Vec3Sample> samples_at(const std::vector<double>& t) {
  std::vector<mfm::io::Vec3Sample> s(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) s[i].t_s = t[i];
  return s;
}

TEST(TimeSeries, FirstAtOrAfterAndFirstAfterAreLowerAndUpperBound) {
  const std::vector<double> t{1.0, 2.0, 2.0, 3.0};
  const auto s = samples_at(t);
  EXPECT_EQ(mfm::io::first_at_or_after(t, 0.5), 0u);
  EXPECT_EQ(mfm::io::first_at_or_after(t, 2.0), 1u);
  EXPECT_EQ(mfm::io::first_at_or_after(s, 2.5), 3u);
  EXPECT_EQ(mfm::io::first_at_or_after(s, 3.5), 4u);
  EXPECT_EQ(mfm::io::first_after(t, 0.5), 0u);
  EXPECT_EQ(mfm::io::first_after(t, 2.0), 3u);
  EXPECT_EQ(mfm::io::first_after(s, 3.0), 4u);
  std::vector<const mfm::io::Vec3Sample*> p;
  for (const auto& x : s) p.push_back(&x);
  EXPECT_EQ(mfm::io::first_after(p, 1.0), 1u);
  EXPECT_EQ(mfm::io::first_at_or_after(p, 1.0), 0u);
}

TEST(TimeSeries, NearestIndexTiesToTheEarlierAndClampsAtTheEnds) {
  const auto s = samples_at({1.0, 2.0, 4.0});
  EXPECT_EQ(mfm::io::nearest_index(s, -5.0), 0u);
  EXPECT_EQ(mfm::io::nearest_index(s, 1.0), 0u);
  EXPECT_EQ(mfm::io::nearest_index(s, 1.4), 0u);
  EXPECT_EQ(mfm::io::nearest_index(s, 1.5), 0u);  // tie: the earlier
  EXPECT_EQ(mfm::io::nearest_index(s, 1.6), 1u);
  EXPECT_EQ(mfm::io::nearest_index(s, 3.0), 1u);  // tie: the earlier
  EXPECT_EQ(mfm::io::nearest_index(s, 3.1), 2u);
  EXPECT_EQ(mfm::io::nearest_index(s, 9.0), 2u);
  EXPECT_EQ(mfm::io::nearest_index(samples_at({7.0}), 0.0), 0u);
}

}  // namespace
