// Wi-Fi fingerprints and the coarse start fix (map/wifi_fingerprints.hpp) on a synthetic floor:
// access points with a log-distance path loss, a survey of lanes 2 m apart, scans placed by
// weighted kNN; a phone that reads 8 dB high still lands; scans that share too few access points
// with the survey get no fix.
#include <gtest/gtest.h>

#include <cmath>

#include "mfm/map/survey_poses.hpp"
#include "mfm/map/wifi_fingerprints.hpp"

namespace {

using mfm::map::WifiScan;

const Eigen::Vector2d kAccessPoints[] = {{0, 0}, {20, 2}, {40, 0}, {5, 18}, {25, 20}, {38, 17}};

// The scan heard at p: RSS = -40 - 25 log10(d / 1 m), plus `offset_dB` and a fixed pseudo-noise
// of up to +-0.5 dB; access points below -95 dBm are not heard.
WifiScan scan_at(const Eigen::Vector2d& p, double t_s, double offset_dB = 0, std::uint64_t bssid0 = 0x202300000000ULL) {
  WifiScan s{t_s, {}};
  for (int i = 0; i < 6; ++i) {
    const double d = std::max(1.0, (p - kAccessPoints[i]).norm());
    const double noise = 0.5 * std::sin(12.9898 * p.x() + 78.233 * p.y() + 37.0 * i);
    const double rss = -40 - 25 * std::log10(d) + noise + offset_dB;
    if (rss > -95) s.readings.emplace_back(bssid0 + static_cast<std::uint64_t>(i), rss);
  }
  return s;
}

// A survey of 11 lanes along x (y = 0, 2, ..., 20), a scan every 2 m, one pose per scan.
mfm::map::WifiFingerprintDb survey(std::size_t* added) {
  std::vector<mfm::io::PoseSample> poses;
  std::vector<WifiScan> scans;
  double t = 0;
  for (int lane = 0; lane <= 10; ++lane)
    for (int k = 0; k <= 20; ++k, t += 1) {
      const Eigen::Vector2d p(2.0 * k, 2.0 * lane);
      poses.push_back({t, Eigen::Vector3d(p.x(), p.y(), 1.3), Eigen::Quaterniond::Identity()});
      scans.push_back(scan_at(p, t));
    }
  scans.push_back(scan_at({1, 1}, t + 5));   // after the poses: no fingerprint
  scans.push_back({0.5, {{0x202300000000ULL, -50.0}}});  // one reading only: no fingerprint
  mfm::map::WifiFingerprintDb db;
  *added = mfm::map::add_fingerprints(scans, mfm::map::PoseInterpolator(poses, 2.0), &db);
  return db;
}

TEST(WifiFingerprints, ScansOfASurveyBecomeFingerprintsAtTheirPoses) {
  std::size_t added = 0;
  const auto db = survey(&added);
  EXPECT_EQ(added, 11u * 21u);
  EXPECT_EQ(db.fingerprints.size(), added);
  EXPECT_EQ(db.access_points.size(), 6u);
  EXPECT_EQ(db.fingerprints[22].p_n_m, Eigen::Vector2d(2, 2));
  for (const auto& f : db.fingerprints)
    for (std::size_t i = 1; i < f.rss_dBm.size(); ++i) EXPECT_LT(f.rss_dBm[i - 1].first, f.rss_dBm[i].first);
  // Readings of one scan group by their time.
  const auto scans = mfm::map::wifi_scans({{1, 7, 2437, -60}, {1, 8, 2437, -61}, {5, 7, 2437, -62}});
  ASSERT_EQ(scans.size(), 2u);
  EXPECT_EQ(scans[0].readings.size(), 2u);
  EXPECT_EQ(scans[1].t_s, 5);
}

TEST(WifiFingerprints, AScanLandsNearWhereItWasHeardEvenFromAPhoneThatReadsHigh) {
  std::size_t added = 0;
  const auto db = survey(&added);
  const Eigen::Vector2d places[] = {{3.3, 4.1}, {17.2, 9.5}, {31.0, 15.2}, {36.4, 3.3}, {9.9, 19.0}, {24.1, 11.7}};
  double worst = 0, worst_offset = 0, worst_uncompensated = 0;
  for (const Eigen::Vector2d& p : places) {
    const auto fix = mfm::map::wifi_fix(db, scan_at(p, 0));
    ASSERT_TRUE(fix.has_value());
    worst = std::max(worst, (fix->p_n_m - p).norm());
    EXPECT_GE(fix->sigma_m, mfm::map::WifiFixOptions().min_sigma_m);
    EXPECT_EQ(fix->neighbours, 4);
    // Another phone, 8 dB high on every access point.
    const auto high = mfm::map::wifi_fix(db, scan_at(p, 0, 8.0));
    ASSERT_TRUE(high.has_value());
    worst_offset = std::max(worst_offset, (high->p_n_m - p).norm());
    mfm::map::WifiFixOptions raw;
    raw.compensate_offset = false;
    worst_uncompensated = std::max(worst_uncompensated, (mfm::map::wifi_fix(db, scan_at(p, 0, 8.0), raw)->p_n_m - p).norm());
  }
  EXPECT_LT(worst, 2.0);  // 1.5 m
  EXPECT_LT(worst_offset, 2.5);  // 1.9 m
  EXPECT_LT(worst_offset, worst_uncompensated) << "the offset compensation did not help";
}

TEST(WifiFingerprints, AScanSharingTooFewAccessPointsGetsNoFix) {
  std::size_t added = 0;
  const auto db = survey(&added);
  // Access points the survey never heard.
  EXPECT_FALSE(mfm::map::wifi_fix(db, scan_at({10, 10}, 0, 0, 0x999900000000ULL)).has_value());
  // Two known ones: fewer than min_common (3).
  WifiScan two = scan_at({10, 10}, 0);
  two.readings.resize(2);
  EXPECT_FALSE(mfm::map::wifi_fix(db, two).has_value());
  EXPECT_FALSE(mfm::map::wifi_fix(mfm::map::WifiFingerprintDb{}, scan_at({10, 10}, 0)).has_value());
}

}  // namespace
