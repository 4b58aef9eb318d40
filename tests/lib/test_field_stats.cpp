// Field statistics along a walk: hand-made profiles with known answers, profiles of hand-made
// recordings, and the statistics of the 36 real IPIN 2023 logs (printed as a table).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/eval/field_stats.hpp"
#include "mfm/eval/stats.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/getsensordata.hpp"
#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using mfm::eval::FieldProfile;

/// A profile sampled every ds over [0, length] with the field f(s).
template <class F>
FieldProfile make_profile(double length, double ds, F&& f) {
  FieldProfile p;
  const auto n = static_cast<int>(std::lround(length / ds));
  for (int i = 0; i <= n; ++i) {
    const double s = i * ds;
    p.s_m.push_back(s);
    p.B_n_uT.push_back(f(s));
  }
  return p;
}

// 1/e crossing of cos(2 pi tau / lambda): tau = lambda * acos(1/e) / (2 pi) = 0.19004 lambda.
double sinusoid_corr_length(double lambda) { return lambda * std::acos(std::exp(-1.0)) / (2 * M_PI); }

TEST(FieldStats, ConstantFieldHasZeroStd) {
  const auto p = make_profile(50, 0.025, [](double) { return Eigen::Vector3d(1.0, 20.0, -44.0); });
  const auto st = mfm::eval::field_stats(p);
  EXPECT_NEAR(st.mean_magnitude_uT, std::sqrt(1.0 + 400 + 44.0 * 44), 1e-9);
  EXPECT_NEAR(st.std_magnitude_uT, 0, 1e-12);
  EXPECT_NEAR(st.std_vertical_uT, 0, 1e-12);
  EXPECT_NEAR(st.std_horizontal_uT, 0, 1e-12);
  EXPECT_NEAR(st.mean_vertical_uT, -44.0, 1e-9);
  EXPECT_NEAR(st.mean_horizontal_uT, std::sqrt(401.0), 1e-9);
  EXPECT_NEAR(st.std_magnitude_detrended_uT, 0, 1e-12);
  EXPECT_EQ(st.samples, 501u);  // 0 .. 50 m every 0.1 m
  EXPECT_NEAR(st.length_m, 50, 1e-9);
}

// |B| = 40 + A sin(2 pi s / lambda): std A / sqrt(2), correlation length 0.19004 lambda.
TEST(FieldStats, SinusoidHasTheAnalyticCorrelationLength) {
  for (const double lambda : {2.0, 4.0, 7.3}) {
    const double A = 3.0;
    const auto p = make_profile(400, 0.01, [&](double s) {
      return Eigen::Vector3d(0, 0, -(40 + A * std::sin(2 * M_PI * s / lambda)));
    });
    const auto st = mfm::eval::field_stats(p);
    EXPECT_NEAR(st.mean_magnitude_uT, 40, 0.01) << lambda;
    EXPECT_NEAR(st.std_magnitude_uT, A / std::sqrt(2.0), 0.01) << lambda;
    EXPECT_NEAR(st.std_vertical_uT, A / std::sqrt(2.0), 0.01) << lambda;
    EXPECT_NEAR(st.std_horizontal_uT, 0, 1e-12);
    EXPECT_NEAR(st.corr_length_m, sinusoid_corr_length(lambda), 0.005) << lambda;
    // A 10 m moving average of a short sinusoid is nearly zero: detrending changes little.
    EXPECT_NEAR(st.corr_length_detrended_m, sinusoid_corr_length(lambda), 0.01) << lambda;
  }
}

// The centred moving average removes a linear trend exactly; what is left is the sinusoid.
TEST(FieldStats, MovingAverageDetrendingRemovesALinearTrend) {
  const auto trend = make_profile(120, 0.02, [](double s) { return Eigen::Vector3d(0, 0, -(30 + 0.1 * s)); });
  const auto t = mfm::eval::field_stats(trend);
  EXPECT_GT(t.std_magnitude_uT, 3.0);      // 12 uT over 120 m: 12 / sqrt(12) = 3.46
  EXPECT_GT(t.corr_length_m, 20.0);        // a trend is "correlated" over the whole walk
  EXPECT_LT(t.std_magnitude_detrended_uT, 1e-9);
  EXPECT_EQ(t.detrended_samples, t.samples - 100);  // 5 m (50 samples) dropped at each end

  const double lambda = 2.0, A = 2.0;
  const auto both = make_profile(120, 0.02, [&](double s) {
    return Eigen::Vector3d(0, 0, -(30 + 0.1 * s + A * std::sin(2 * M_PI * s / lambda)));
  });
  const auto b = mfm::eval::field_stats(both);
  EXPECT_GT(b.corr_length_m, 5.0);
  EXPECT_NEAR(b.corr_length_detrended_m, sinusoid_corr_length(lambda), 0.01);
  EXPECT_NEAR(b.std_magnitude_detrended_uT, A / std::sqrt(2.0), 0.02);
}

TEST(FieldStats, ResamplingAveragesStandingStillAndInterpolates) {
  FieldProfile p;
  p.s_m = {0.0, 1.0, 1.0, 1.0, 2.0};
  p.B_n_uT = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 2),
              Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(0, 0, 2)};
  const auto r = mfm::eval::resample_profile(p, 0.5);
  ASSERT_EQ(r.s_m.size(), 5u);
  EXPECT_DOUBLE_EQ(r.B_n_uT[1].z(), 1.0);  // halfway to the mean 2 of the three samples at s = 1
  EXPECT_DOUBLE_EQ(r.B_n_uT[2].z(), 2.0);
  EXPECT_DOUBLE_EQ(r.B_n_uT[4].z(), 2.0);
  EXPECT_DOUBLE_EQ(r.s_m[3], 1.5);
}

TEST(FieldStats, ShortProfileHasNoDetrendedStatistics) {
  const auto p = make_profile(5, 0.1, [](double s) { return Eigen::Vector3d(0, 0, -40 - std::sin(s)); });
  const auto st = mfm::eval::field_stats(p);
  EXPECT_TRUE(std::isnan(st.std_magnitude_detrended_uT));
  EXPECT_TRUE(std::isnan(st.corr_length_detrended_m));
  EXPECT_EQ(st.detrended_samples, 0u);
}

TEST(FieldStats, BadProfilesThrow) {
  FieldProfile p;
  p.s_m = {0.0, 1.0};
  p.B_n_uT = {Eigen::Vector3d::Zero()};
  EXPECT_THROW(mfm::eval::field_stats(p), std::invalid_argument);  // sizes differ
  p.B_n_uT.push_back(Eigen::Vector3d::Zero());
  p.s_m = {1.0, 0.5};
  EXPECT_THROW(mfm::eval::field_stats(p), std::invalid_argument);  // s decreases
  p.s_m = {0.0, NAN};
  EXPECT_THROW(mfm::eval::field_stats(p), std::invalid_argument);
  p.s_m = {0.0, 1.0};
  mfm::eval::FieldStatsOptions o;
  o.step_m = 0;
  EXPECT_THROW(mfm::eval::field_stats(p, o), std::invalid_argument);
  EXPECT_NO_THROW(mfm::eval::field_stats(p));
}

TEST(FieldStats, CorrelationLengthUndefinedCases) {
  EXPECT_TRUE(std::isnan(mfm::eval::correlation_length({1.0, 1.0, 1.0}, 0.1)));
  EXPECT_TRUE(std::isnan(mfm::eval::correlation_length({1.0}, 0.1)));
}

TEST(FieldProfiles, FromTruthUsesHorizontalPathLength) {
  mfm::io::Recording rec;
  EXPECT_THROW(mfm::eval::profile_from_truth(rec), std::invalid_argument);
  for (int k = 0; k <= 10; ++k) {  // 3-4-5 steps east-north, climbing 1 m per step (ignored)
    mfm::io::PoseSample ps;
    ps.t_s = k;
    ps.p_n_m = Eigen::Vector3d(3.0 * k, 4.0 * k, 1.0 * k);
    rec.truth.push_back(ps);
  }
  EXPECT_THROW(mfm::eval::profile_from_truth(rec), std::invalid_argument);  // no field yet
  for (int j = -2; j <= 22; ++j) rec.truth_field_n_uT.push_back({0.5 * j, Eigen::Vector3d(0, 0, j)});
  const auto p = mfm::eval::profile_from_truth(rec);
  ASSERT_EQ(p.s_m.size(), 21u);  // t = 0 .. 10 every 0.5 s
  EXPECT_DOUBLE_EQ(p.s_m.front(), 0.0);
  EXPECT_DOUBLE_EQ(p.s_m[5], 12.5);  // t = 2.5 s: 5 m per second
  EXPECT_DOUBLE_EQ(p.s_m.back(), 50.0);
  EXPECT_DOUBLE_EQ(p.B_n_uT[5].z(), 5.0);
}

/// A recording walked through landmarks (0,0)@0 s, (10,0)@10 s, (10,0)@15 s (pressed twice), (10,5)@20 s,
/// with orientation and magnetometer at 10 Hz from -1 s to 21 s (the same times).
mfm::io::Recording landmark_recording(const Eigen::Vector3d& M_n, const Eigen::Vector3d& b_b) {
  mfm::io::Recording rec;
  rec.landmarks = {{0.0, {0, 0}, 0}, {10.0, {10, 0}, 0}, {15.0, {10, 0}, 0}, {20.0, {10, 5}, 0}};
  std::swap(rec.landmarks[1], rec.landmarks[3]);  // taken in time order whatever the stored order
  for (int i = -10; i <= 210; ++i) {
    const double t = 0.1 * i;
    const Eigen::Vector3d phi(1.2 * std::sin(0.9 * t), 0.8 * std::cos(1.7 * t), 3.0 * std::sin(0.3 * t));
    const Eigen::Matrix3d C = mfm::so3_exp(phi);
    rec.orientation.push_back({t, Eigen::Quaterniond(C)});
    rec.mag_uT.push_back({t, C.transpose() * M_n + b_b});
  }
  return rec;
}

TEST(FieldProfiles, FromLandmarksInterpolatesInTimeAndHandlesARepeatedLandmark) {
  const Eigen::Vector3d M(1.4, 20.3, -44.5), b(35.0, -60.0, 12.5);
  const auto rec = landmark_recording(M, b);
  const auto cal = mfm::eval::calibrate_mag_over_landmarks(rec);
  EXPECT_TRUE(cal.observable);
  EXPECT_EQ(cal.samples, 201u);  // 0 .. 20 s
  EXPECT_LT((cal.bias_b_uT - b).norm(), 1e-3);
  EXPECT_LT((cal.field_n_uT - M).norm(), 1e-3);

  const auto p = mfm::eval::profile_from_landmarks(rec, b);
  ASSERT_EQ(p.s_m.size(), 201u);
  EXPECT_NEAR(p.s_m[0], 0.0, 1e-12);
  EXPECT_NEAR(p.s_m[50], 5.0, 1e-9);    // t = 5 s
  EXPECT_NEAR(p.s_m[100], 10.0, 1e-9);  // t = 10 s
  EXPECT_NEAR(p.s_m[125], 10.0, 1e-9);  // t = 12.5 s: standing at the repeated landmark
  EXPECT_NEAR(p.s_m[175], 12.5, 1e-9);  // t = 17.5 s
  EXPECT_NEAR(p.s_m[200], 15.0, 1e-9);
  for (const auto& B : p.B_n_uT) EXPECT_LT((B - M).norm(), 1e-9);  // Eq. 5 with the true bias
  const auto st = mfm::eval::field_stats(p);
  EXPECT_NEAR(st.std_magnitude_uT, 0, 1e-9);
  EXPECT_NEAR(st.length_m, 15.0, 1e-9);

  auto no_lm = rec;
  no_lm.landmarks.resize(1);
  EXPECT_THROW(mfm::eval::profile_from_landmarks(no_lm, b), std::invalid_argument);
  auto no_ori = rec;
  no_ori.orientation.clear();
  EXPECT_THROW(mfm::eval::calibrate_mag_over_landmarks(no_ori), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------------
// Real data: the 36 IPIN 2023 logs. Prints one row per log and the medians.
//
// Three biases per log: (1) Eqs. 1-5 without reference (what the brief asks; reported with its
// observability), (2) Eqs. 1-5 with the vertical component fixed at an approximate IGRF value, and
// (3) b = 0. The MAGN records turn out to be Android's calibrated TYPE_MAGNETIC_FIELD (accuracy flag 3
// over every landmark span; the ~110 uT readings are the first seconds, flag 0, before Android's
// calibration converged), so (3) is the best available figure for the mean field.

struct Variant {
  mfm::MagCalibrationResult<double> cal;
  mfm::eval::FieldStats st;
};

struct Row {
  std::string name, device;
  int floor = 0;
  Variant none, vert, zero;
};

template <class F>
double median_of(const std::vector<Row>& rows, F get) {
  std::vector<double> v;
  for (const auto& r : rows)
    if (std::isfinite(get(r))) v.push_back(get(r));
  return v.empty() ? NAN : mfm::eval::quantile(v, 0.5);
}

void print_stats_cells(const mfm::eval::FieldStats& s) {
  std::printf(" %7.2f %6.2f %7.2f %6.2f %6.2f %6.2f %5.2f %5.2f %5.2f", s.mean_magnitude_uT, s.std_magnitude_uT,
              s.mean_vertical_uT, s.std_vertical_uT, s.mean_horizontal_uT, s.std_horizontal_uT, s.corr_length_m,
              s.std_magnitude_detrended_uT, s.corr_length_detrended_m);
}

void print_stats_medians(const std::vector<Row>& rows, Variant Row::*v) {
  const auto med = [&](double mfm::eval::FieldStats::*field) {
    return median_of(rows, [&](const Row& r) { return (r.*v).st.*field; });
  };
  mfm::eval::FieldStats m;
  for (auto f : {&mfm::eval::FieldStats::mean_magnitude_uT, &mfm::eval::FieldStats::std_magnitude_uT,
                 &mfm::eval::FieldStats::mean_vertical_uT, &mfm::eval::FieldStats::std_vertical_uT,
                 &mfm::eval::FieldStats::mean_horizontal_uT, &mfm::eval::FieldStats::std_horizontal_uT,
                 &mfm::eval::FieldStats::corr_length_m, &mfm::eval::FieldStats::std_magnitude_detrended_uT,
                 &mfm::eval::FieldStats::corr_length_detrended_m})
    m.*f = med(f);
  print_stats_cells(m);
}

TEST(FieldStatsReal, AllIpinLogs) {
  MFM_REQUIRE_DATA(logs, "ipin2023_track3/logs");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(logs))
    if (e.path().filename().string().rfind("IPIN2023_T3_", 0) == 0) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 36u);
  mfm::io::GetSensorDataOptions gso;
  gso.origin = {49.46115181, 11.11114911, 0.0};
  // -44.4 uT (up) is an approximate IGRF value for Nuremberg in 2023 (inclination ~65 deg, total
  // ~49 uT), quoted, not computed here.
  mfm::MagCalibrationOptions<double> vert;
  vert.reference = mfm::MagReference::kVertical;
  vert.vertical_n_uT = -44.4;

  std::vector<Row> rows;
  for (const auto& f : files) {
    const auto rec = mfm::io::import_getsensordata(f, gso);
    Row r;
    const std::string n = f.filename().string();  // IPIN2023_T3_TrainingTrial01_repetition01.txt.gz
    r.name = "T" + n.substr(n.find("Trial") + 5, 2) + "r" + n.substr(n.find("repetition") + 10, 2);
    r.device = rec.meta.device.model;
    r.floor = rec.landmarks.front().floor;
    r.none.cal = mfm::eval::calibrate_mag_over_landmarks(rec);
    r.vert.cal = mfm::eval::calibrate_mag_over_landmarks(rec, vert);
    r.zero.cal.bias_b_uT.setZero();
    for (Variant* v : {&r.none, &r.vert, &r.zero})
      v->st = mfm::eval::field_stats(mfm::eval::profile_from_landmarks(rec, v->cal.bias_b_uT));
    rows.push_back(r);
  }

  std::printf("\nIPIN 2023 Track 3, 36 logs: B_n = C_b_n (m_b - b) (Eq. 5), C_b_n = Android rotation vector, distance\n"
              "linear in time between landmarks, resampled every 0.1 m, trend = 10 m centred moving average.\n"
              "cond = 1 - sigma_max(mean C_b_n) (observable if >= 0.01), gain = 1/sqrt(cond).\n"
              "[uT]: b = bias, |B| magnitude, Up = vertical (ENU z), Hor = horizontal magnitude; L = correlation length\n"
              "[m] (1/e) raw / detrended; stdDt = std of |B| minus its 10 m moving average.\n");
  const char* stats_head = " mean|B| std|B|  meanUp  stdUp meanHor stdHor L_raw stdDt  L_dt";
  std::printf("\nTable 1: bias by Eqs. 1-5 without reference (b_x, b_y, b_z), with the vertical fixed (|b|v); field "
              "statistics with the no-reference bias.\n");
  std::printf("%-6s %-8s %3s %6s %7s %5s %6s %6s %6s %5s |%s\n", "log", "device", "flr", "len_m", "cond", "gain", "b_x",
              "b_y", "b_z", "|b|v", stats_head);
  for (const auto& r : rows) {
    const auto& c = r.none.cal;
    std::printf("%-6s %-8s %3d %6.1f %7.4f %5.1f %6.1f %6.1f %6.1f %5.1f |", r.name.c_str(), r.device.c_str(), r.floor,
                r.none.st.length_m, c.conditioning, c.error_gain, c.bias_b_uT.x(), c.bias_b_uT.y(), c.bias_b_uT.z(),
                r.vert.cal.bias_b_uT.norm());
    print_stats_cells(r.none.st);
    std::printf("\n");
  }
  std::printf("%-6s %-8s %3s %6.1f %7.4f %5.1f %6s %6s %6s %5.1f |", "median", "", "",
              median_of(rows, [](const Row& r) { return r.none.st.length_m; }),
              median_of(rows, [](const Row& r) { return r.none.cal.conditioning; }),
              median_of(rows, [](const Row& r) { return r.none.cal.error_gain; }), "", "", "",
              median_of(rows, [](const Row& r) { return r.vert.cal.bias_b_uT.norm(); }));
  print_stats_medians(rows, &Row::none);
  int observable = 0;
  for (const auto& r : rows) observable += r.none.cal.observable ? 1 : 0;
  std::printf("\nobservable without reference: %d of %zu; median |b| without reference %.1f uT\n", observable, rows.size(),
              median_of(rows, [](const Row& r) { return r.none.cal.bias_b_uT.norm(); }));

  std::printf("\nTable 2: field statistics with b = 0 (Android-calibrated MAGN) | with the vertical-reference bias.\n");
  std::printf("%-6s %-8s %3s |%s |%s\n", "log", "device", "flr", stats_head, stats_head);
  for (const auto& r : rows) {
    std::printf("%-6s %-8s %3d |", r.name.c_str(), r.device.c_str(), r.floor);
    print_stats_cells(r.zero.st);
    std::printf(" |");
    print_stats_cells(r.vert.st);
    std::printf("\n");
  }
  std::printf("%-6s %-8s %3s |", "median", "", "");
  print_stats_medians(rows, &Row::zero);
  std::printf(" |");
  print_stats_medians(rows, &Row::vert);
  std::printf("\n");
  std::fflush(stdout);
  std::cout << std::flush;

  for (const auto& r : rows) {
    SCOPED_TRACE(r.name);
    EXPECT_FALSE(r.none.cal.observable);  // a fixed reading pose turned about the vertical (see the core test)
    EXPECT_LT(r.none.cal.bias_b_uT.norm(), 200.0);
    EXPECT_LT(r.vert.cal.bias_b_uT.norm(), 200.0);
    for (const Variant* v : {&r.none, &r.vert, &r.zero}) {
      EXPECT_GT(v->st.std_magnitude_uT, 0.3);
      EXPECT_LT(v->st.std_magnitude_uT, 20.0);
      EXPECT_GT(v->st.corr_length_m, 0.2);
      EXPECT_LT(v->st.corr_length_m, 30.0);
      EXPECT_GT(v->st.corr_length_detrended_m, 0.2);
      EXPECT_LT(v->st.corr_length_detrended_m, 30.0);
      EXPECT_GT(v->st.length_m, 30.0);
    }
    // The mean magnitude needs the bias along the body's up direction, which the no-reference
    // calibration does not determine here: bound it only where the bias is known or fixed.
    for (const Variant* v : {&r.vert, &r.zero}) {
      EXPECT_GT(v->st.mean_magnitude_uT, 20.0);
      EXPECT_LT(v->st.mean_magnitude_uT, 70.0);
    }
  }
}

}  // namespace
