// The phone PDR over whole recordings (pdr/pdr_run.hpp): a simulated walk with the phone pitched in
// the reading pose, started from the true pose, against its truth; a real IPIN walk of the tuning
// set (floor 0) against its landmarks; the trajectory file; bad input.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include "mfm/eval/stats.hpp"
#include "mfm/eval/trajectory_eval.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/track_files.hpp"
#include "mfm/pdr/pdr_run.hpp"
#include "mfm/sim/scenario.hpp"
#include "test_data.hpp"

namespace {

using namespace mfm;

struct SimRun {
  io::Recording rec;
  pdr::PdrTrack track;
  double walked_m = 0, rms_m = 0, final_m = 0, heading_end_rad = 0;
  long true_steps = 0;
};

/// One simulated test walk (default world, seed-fixed walker) located from its true pose at 4 s.
SimRun run_sim_walk(std::uint64_t seed, double pitch_deg) {
  SimRun r;
  const sim::World world = sim::default_world(seed);
  sim::Rng rng(seed * 7 + 1);
  sim::WalkPlan plan = sim::test_route(world.floor, rng);
  sim::WalkerParams walker = sim::random_walker(rng);
  walker.phone_pitch_deg = pitch_deg;
  const sim::Walk walk(plan, walker, rng);
  sim::RecordingSpec spec{"test", &sim::phone_profile("pixel2"), false, {}, 0.0};
  r.rec = sim::simulate_recording(world, walk, spec, rng);
  for (double t : walk.step_times()) r.true_steps += t > 4.0 ? 1 : 0;
  std::size_t k = 0;
  while (r.rec.truth[k].t_s < 4.0) ++k;
  const auto& t0 = r.rec.truth[k];
  pdr::PdrRunOptions o;
  o.start_time_s = t0.t_s;
  o.start_xy_m = t0.p_n_m.head<2>();
  double psi0 = 0;
  EXPECT_TRUE(device_heading<double>(t0.q_b_n.toRotationMatrix(), &psi0));
  o.start_heading_rad = psi0;
  o.start_heading_sigma_rad = 0.01;
  r.track = pdr::run_pdr(r.rec, o);
  double se = 0;
  std::size_t j = k, n = 0;
  Eigen::Vector2d last = t0.p_n_m.head<2>();
  for (const auto& e : r.track.epochs) {
    while (j + 1 < r.rec.truth.size() && r.rec.truth[j + 1].t_s <= e.t_s) ++j;
    const auto& T = r.rec.truth[j];
    r.walked_m += (T.p_n_m.head<2>() - last).norm();
    last = T.p_n_m.head<2>();
    se += (e.p_n_m.head<2>() - T.p_n_m.head<2>()).squaredNorm();
    ++n;
    double psi_t = 0;
    device_heading<double>(T.q_b_n.toRotationMatrix(), &psi_t);
    r.heading_end_rad = wrap_pi(e.heading_rad - psi_t);
    r.final_m = (e.p_n_m.head<2>() - T.p_n_m.head<2>()).norm();
  }
  r.rms_m = std::sqrt(se / double(n));
  return r;
}

// The reading pose of the real logs (50 deg) and a steeper one: the pseudo-velocity acts in the level
// heading frame, so both walk like the truth. Bounds: measured 1.5-6 % RMS of the distance over 16
// simulated walks (docs/results.md); a body-frame forward constraint on a pitched phone, a wrong
// heading frame or a broken step detector are far outside them.
TEST(PdrRun, SimulatedPitchedPhoneFollowsTheTruth) {
  for (double pitch : {50.0, 70.0}) {
    const SimRun r = run_sim_walk(3, pitch);
    ASSERT_GT(r.walked_m, 60.0);
    EXPECT_LT(r.rms_m / r.walked_m, 0.08) << "pitch " << pitch << ": RMS " << r.rms_m << " m over " << r.walked_m << " m";
    EXPECT_LT(std::abs(r.heading_end_rad), 10.0 * kDegToRad<double>) << "pitch " << pitch;
    // Steps detected vs the walker's true steps (measured 194-195 of 206: the first steps after each
    // pause, before the slow mean settles, are missed).
    EXPECT_NEAR(double(r.track.counters.steps), double(r.true_steps), 0.08 * double(r.true_steps)) << "pitch " << pitch;
    EXPECT_EQ(r.track.counters.gaps, 0);
    EXPECT_EQ(r.track.heading_source, "caller");
  }
}

// Real data, tuning walk (floor 0, trial 01, repetition 01; the step model's defaults were checked on
// floor 0): the distance walked between consecutive landmarks is what the PDR says (heading aside).
TEST(PdrRun, RealWalkDistancesBetweenLandmarksMatch) {
  MFM_REQUIRE_DATA(data, "ipin2023_track3/logs");
  io::GetSensorDataOptions opt;
  opt.origin = {49.46115181, 11.11114911, 0.0};
  const io::Recording rec =
      io::import_getsensordata(data / "IPIN2023_T3_TrainingTrial01_repetition01.txt.gz", opt);
  ASSERT_GE(rec.landmarks.size(), 10u);
  pdr::PdrRunOptions o;
  o.start_time_s = rec.landmarks.front().t_s;
  o.start_xy_m = rec.landmarks.front().p_n_m;
  const pdr::PdrTrack track = pdr::run_pdr(rec, o);
  EXPECT_EQ(track.heading_source, "orientation");
  io::Trajectory traj;
  for (const auto& e : track.epochs) {
    traj.t_s.push_back(e.t_s);
    traj.p_n_m.push_back(e.p_n_m.head<2>());
  }
  std::vector<double> ratios;
  for (std::size_t i = 0; i + 1 < rec.landmarks.size(); ++i) {
    const double d_true = (rec.landmarks[i + 1].p_n_m - rec.landmarks[i].p_n_m).norm();
    if (d_true < 3.0) continue;  // e.g. the pause at the far end
    Eigen::Vector2d a = o.start_xy_m, b;  // the track starts at the first epoch after landmark 0
    if (i > 0) {
      ASSERT_TRUE(eval::position_at(traj, rec.landmarks[i].t_s, &a));
    }
    ASSERT_TRUE(eval::position_at(traj, rec.landmarks[i + 1].t_s, &b));
    ratios.push_back((b - a).norm() / d_true);
  }
  ASSERT_GE(ratios.size(), 8u);
  const double median = eval::quantile(ratios, 0.5);
  EXPECT_GT(median, 0.85);
  EXPECT_LT(median, 1.15);
}

TEST(PdrRun, TrajectoryFileReadsBack) {
  const SimRun r = run_sim_walk(4, 50.0);
  const auto dir = test::scratch_dir("pdr_run_csv");
  const auto path = dir / "traj.csv";
  io::write_track_csv(r.track.epochs, path, "pdr", r.rec.meta.origin, true);
  const io::Trajectory t = io::read_track_csv(path);
  ASSERT_EQ(t.t_s.size(), r.track.epochs.size());
  EXPECT_NEAR((t.p_n_m.back() - r.track.epochs.back().p_n_m.head<2>()).norm(), 0.0, 1e-6);
  const std::string text = io::read_text_file(path);
  EXPECT_EQ(text.substr(0, text.find('\n')),
            std::string(r.rec.meta.origin ? "t_s,x_m,y_m,lat_deg,lon_deg," : "t_s,x_m,y_m,") +
                "heading_deg,heading_sigma_deg,sigma_m,step_scale,mode,motion,match,match_score");
  EXPECT_THROW(io::write_track_csv(r.track.epochs, path, "pdr", r.rec.meta.origin, false), std::runtime_error);
}

TEST(PdrRun, UnusableInputIsAClearError) {
  io::Recording rec;
  EXPECT_THROW(pdr::run_pdr(rec, {}), std::invalid_argument);
  const SimRun r = run_sim_walk(4, 50.0);
  pdr::PdrRunOptions o;
  o.start_time_s = r.rec.acc_mps2.back().t_s + 10.0;
  EXPECT_THROW(pdr::run_pdr(r.rec, o), std::invalid_argument);
  o.start_time_s.reset();
  o.heading_source = pdr::HeadingSource::Orientation;  // the simulated phone records no orientation
  EXPECT_THROW(pdr::run_pdr(r.rec, o), std::invalid_argument);
}

}  // namespace

namespace {

// Measurements for docs/results.md (not properties; run by hand):
//   MFM_PDR_SIM=<scenario>/tests build/tests/mfm_tests --gtest_also_run_disabled_tests
//     --gtest_filter='PdrRun.DISABLED_SimulatedWalksFigures'   (one command line)
// Each simulated test walk from its true pose at 4 s: RMS and final error as % of the distance,
// heading error at the end per 100 m, mean NEES of the horizontal position (2 degrees of freedom).
TEST(PdrRun, DISABLED_SimulatedWalksFigures) {
  const char* dir = std::getenv("MFM_PDR_SIM");
  if (!dir) GTEST_SKIP() << "set MFM_PDR_SIM to a simulated scenario's tests/ directory";
  std::vector<double> rel_rms, rel_final, drift, nees_all;
  std::vector<std::filesystem::path> walks;
  for (const auto& d : std::filesystem::directory_iterator(dir)) walks.push_back(d.path());
  std::sort(walks.begin(), walks.end());
  for (const auto& w : walks) {
    const io::Recording rec = io::read_recording(w);
    std::size_t k = 0;
    while (rec.truth[k].t_s < 4.0) ++k;
    const auto& t0 = rec.truth[k];
    pdr::PdrRunOptions o;
    o.start_time_s = t0.t_s;
    o.start_xy_m = t0.p_n_m.head<2>();
    o.start_sigma_m = 0.01;
    double psi0 = 0;
    ASSERT_TRUE(device_heading<double>(t0.q_b_n.toRotationMatrix(), &psi0));
    o.start_heading_rad = psi0;
    o.start_heading_sigma_rad = 0.5 * kDegToRad<double>;
    const pdr::PdrTrack tr = pdr::run_pdr(rec, o);
    double walked = 0, se = 0, nees = 0, fin = 0, head = 0;
    std::size_t j = k, n = 0;
    Eigen::Vector2d last = t0.p_n_m.head<2>();
    for (const auto& e : tr.epochs) {
      while (j + 1 < rec.truth.size() && rec.truth[j + 1].t_s <= e.t_s) ++j;
      const auto& T = rec.truth[j];
      walked += (T.p_n_m.head<2>() - last).norm();
      last = T.p_n_m.head<2>();
      const Eigen::Vector2d err = e.p_n_m.head<2>() - T.p_n_m.head<2>();
      se += err.squaredNorm();
      nees += err.dot(e.P_xy_m2.inverse() * err);
      ++n;
      double psi_t = 0;
      device_heading<double>(T.q_b_n.toRotationMatrix(), &psi_t);
      head = wrap_pi(e.heading_rad - psi_t) * kRadToDeg<double>;
      fin = err.norm();
    }
    const double rms = std::sqrt(se / double(n));
    std::printf("%-20s walked %6.1f m  RMS %5.2f m (%4.1f %%)  final %5.2f m (%4.1f %%)  heading end %+6.1f deg  NEES %5.1f\n",
                w.filename().c_str(), walked, rms, 100 * rms / walked, fin, 100 * fin / walked, head, nees / double(n));
    rel_rms.push_back(100 * rms / walked);
    rel_final.push_back(100 * fin / walked);
    drift.push_back(std::abs(head) / walked * 100);
    nees_all.push_back(nees / double(n));
  }
  ASSERT_FALSE(rel_rms.empty());
  const auto mean = [](const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size()); };
  std::printf("%zu walks: RMS %.2f %% of distance (mean; max %.2f), final %.2f %% (mean; max %.2f), |heading| at the end "
              "%.2f deg per 100 m (mean; max %.2f), mean NEES %.2f (2 dof: consistent is 2)\n",
              rel_rms.size(), mean(rel_rms), *std::max_element(rel_rms.begin(), rel_rms.end()), mean(rel_final),
              *std::max_element(rel_final.begin(), rel_final.end()), mean(drift),
              *std::max_element(drift.begin(), drift.end()), mean(nees_all));
}

// Real IPIN logs, PDR from the first landmark (position only, heading from the phone), errors at
// every later landmark; floor 0 (trials 01-05: where the parameters were chosen) and floor -2
// (trials 21-27: held out):
//   build/tests/mfm_tests --gtest_also_run_disabled_tests --gtest_filter='PdrRun.DISABLED_IpinFigures'
TEST(PdrRun, DISABLED_IpinFigures) {
  MFM_REQUIRE_DATA(data, "ipin2023_track3/logs");
  std::vector<std::filesystem::path> logs;
  for (const auto& f : std::filesystem::directory_iterator(data)) logs.push_back(f.path());
  std::sort(logs.begin(), logs.end());
  std::map<std::string, std::vector<double>> pooled;
  std::map<std::string, std::vector<double>> per_log_rms;
  for (const auto& f : logs) {
    io::GetSensorDataOptions opt;
    opt.origin = {49.46115181, 11.11114911, 0.0};
    const io::Recording rec = io::import_getsensordata(f, opt);
    pdr::PdrRunOptions o;
    o.start_time_s = rec.landmarks.front().t_s;
    o.start_xy_m = rec.landmarks.front().p_n_m;
    const pdr::PdrTrack tr = pdr::run_pdr(rec, o);
    io::Trajectory traj;
    for (const auto& e : tr.epochs) {
      traj.t_s.push_back(e.t_s);
      traj.p_n_m.push_back(e.p_n_m.head<2>());
    }
    const std::vector<io::Landmark> later(rec.landmarks.begin() + 1, rec.landmarks.end());
    const auto err = eval::errors_vs_landmarks(traj, later);
    const auto s = eval::error_stats(err.error_m);
    const std::string name = f.filename().string();
    const std::string set = name.find("Trial0") != std::string::npos ? "floor 0 (tuning)" : "floor -2 (held out)";
    std::printf("%-44s %-20s landmarks %2zu  RMS %6.2f  68%% %6.2f  95%% %6.2f m\n", name.c_str(), set.c_str(), s.n, s.rms,
                s.p68, s.p95);
    pooled[set].insert(pooled[set].end(), err.error_m.begin(), err.error_m.end());
    pooled["all"].insert(pooled["all"].end(), err.error_m.begin(), err.error_m.end());
    per_log_rms[set].push_back(s.rms);
    per_log_rms["all"].push_back(s.rms);
  }
  for (const auto& [set, e] : pooled) {
    const auto s = eval::error_stats(e);
    std::printf("%-20s logs %2zu landmarks %3zu  RMS %6.2f  68%% %6.2f  95%% %6.2f m  median of log RMS %5.2f m\n",
                set.c_str(), per_log_rms[set].size(), s.n, s.rms, s.p68, s.p95, eval::quantile(per_log_rms[set], 0.5));
  }
}

}  // namespace
