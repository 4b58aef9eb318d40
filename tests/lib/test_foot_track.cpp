// The foot-mounted INS over simulated walks (pdr/foot_track.hpp): horizontal error against the
// true foot track as a fraction of the distance walked, stance detection against the walker's true
// stance, a gap inside a stance, the initial pose from the first still samples, and input errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/pdr/foot_track.hpp"
#include "mfm/sim/scenario.hpp"

namespace {

using namespace mfm::sim;

/// A simulated test walk (corridor, two room loops, a stop: ~100-160 m, ~2 min) with the foot IMU.
struct FootWalk {
  World world;
  Rng rng;
  WalkPlan plan;
  Walk walk;
  mfm::io::Recording rec;
  FootWalk(std::uint64_t world_seed, std::uint64_t walk_seed)
      : world(default_world(world_seed)), rng(walk_seed), plan(test_route(world.floor, rng)),
        walk(plan, random_walker(rng), rng), rec(record()) {}
  mfm::io::Recording record() {
    RecordingSpec spec{"survey", &phone_profile("pixel2"), true, {}, 0.05};
    return simulate_recording(world, walk, spec, rng);
  }
};

/// Errors of a foot track against the recording's truth_foot (sample i of foot_imu and of
/// truth_foot are the same instant).
struct TrackErrors {
  double distance_m = 0, final_m = 0, rms_m = 0, max_m = 0, stance_agreement = 0, stance_fraction = 0;
  double final_heading_rad = 0;
};

TrackErrors evaluate(const mfm::pdr::FootTrack& track, const FootWalk& w) {
  const auto& truth = w.rec.truth_foot;
  TrackErrors e;
  EXPECT_EQ(track.epochs.size(), truth.size());
  const std::size_t n = std::min(track.epochs.size(), truth.size());
  if (n == 0) return e;
  double sum2 = 0;
  long agree = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) e.distance_m += (truth[i].p_n_m - truth[i - 1].p_n_m).head<2>().norm();
    const double err = (track.epochs[i].p_n_m - truth[i].p_n_m).head<2>().norm();
    sum2 += err * err;
    e.max_m = std::max(e.max_m, err);
    agree += track.epochs[i].stance == w.walk.foot_in_stance(truth[i].t_s);
  }
  e.final_m = (track.epochs[n - 1].p_n_m - truth[n - 1].p_n_m).head<2>().norm();
  e.rms_m = std::sqrt(sum2 / static_cast<double>(n));
  e.stance_agreement = static_cast<double>(agree) / static_cast<double>(n);
  e.stance_fraction = track.stance_fraction();
  double y_est = 0, y_true = 0;
  mfm::foot_toe_yaw<double>(track.epochs[n - 1].q_b_n.toRotationMatrix(), &y_est);
  mfm::foot_toe_yaw<double>(truth[n - 1].q_b_n.toRotationMatrix(), &y_true);
  e.final_heading_rad = mfm::wrap_pi(y_est - y_true);
  std::printf("[ info     ] walked %.1f m: final %.3f m (%.3f %%), RMS %.3f m (%.3f %%), max %.3f m, heading %.3f deg, "
              "stance %.3f, agreement %.4f\n",
              e.distance_m, e.final_m, 100 * e.final_m / e.distance_m, e.rms_m, 100 * e.rms_m / e.distance_m, e.max_m,
              e.final_heading_rad * 180 / 3.141592653589793, e.stance_fraction, e.stance_agreement);
  return e;
}

// From the true initial pose, over two simulated walks with the foot IMU of the survey rig
// (turn-on biases, bias walk, scale and misalignment errors, noise, timestamp jitter): the horizontal
// error stays a small fraction of the distance walked, and SHOE agrees with the true stance.
// Measured: 128.7 m and 142.4 m walked, final 0.45 % and 0.20 %, RMS 0.28 % and 0.10 %, heading
// 0.07 and 0.10 deg, agreement 0.985 and 0.984. The bounds (final 1 %, RMS 0.6 %) fail without the
// zero-angular-rate update (RMS 1.0 % and 3.4 %), without zero-velocity updates (65-110 %) and
// with a threshold that takes most of the swing for stance (gamma 1e7: 11-34 %).
TEST(FootTrack, SimulatedWalksStayWithinAFractionOfAPercentOfTheDistance) {
  for (const auto& seeds : {std::pair<std::uint64_t, std::uint64_t>{3, 21}, {4, 22}}) {
    const FootWalk w(seeds.first, seeds.second);
    ASSERT_FALSE(w.rec.foot_imu.empty());
    ASSERT_EQ(w.rec.foot_imu.size(), w.rec.truth_foot.size());
    const mfm::pdr::FootTrack track = mfm::pdr::run_foot_ins(w.rec.foot_imu, mfm::pdr::initial_pose_from_truth(w.rec));
    const TrackErrors e = evaluate(track, w);
    EXPECT_GT(e.distance_m, 80.0);
    EXPECT_LT(e.final_m, 0.01 * e.distance_m) << "walk " << seeds.second;
    EXPECT_LT(e.rms_m, 0.006 * e.distance_m) << "walk " << seeds.second;
    EXPECT_LT(std::abs(e.final_heading_rad), 2.0 * mfm::kDegToRad<double>);
    EXPECT_GT(e.stance_agreement, 0.95);
    EXPECT_GT(e.stance_fraction, 0.5);
    EXPECT_LT(e.stance_fraction, 0.75);
    EXPECT_EQ(track.gaps, 0);
    EXPECT_EQ(track.invalid_samples, 0);
    EXPECT_EQ(track.skipped_before_start, 0);
    EXPECT_GT(track.zupts_applied, track.stance_epochs * 99 / 100);
    // The position sigma is finite and grows with the walk (heading drift is not observed).
    EXPECT_TRUE(track.epochs.back().p_sigma_m.allFinite());
    EXPECT_GT(track.epochs.back().p_sigma_m.head<2>().norm(), track.epochs.front().p_sigma_m.head<2>().norm());
  }
}

// A break of 0.3 s in the foot IMU stream while the walker stands (the stop of the test route):
// reported as one gap, not integrated across, and the track carries on as well as without it.
TEST(FootTrack, GapInsideAStanceIsCountedAndTheTrackCarriesOn) {
  const FootWalk w(3, 21);
  ASSERT_FALSE(w.plan.stops.empty());
  const double t_gap = 5.0 + w.plan.stops.front().first;  // roughly inside the stop
  // Find a moment of 1 s of true stance around there, and cut 0.3 s out of its middle.
  double t0 = -1;
  for (double t = t_gap - 10; t < t_gap + 20 && t0 < 0; t += 0.05) {
    bool still = true;
    for (double u = t; u <= t + 1.0 && still; u += 0.005) still = w.walk.foot_in_stance(u);
    if (still) t0 = t + 0.35;
  }
  ASSERT_GT(t0, 0) << "no 1 s stance near the stop";
  std::vector<mfm::io::ImuSample> imu;
  std::vector<mfm::io::PoseSample> truth;
  for (std::size_t i = 0; i < w.rec.foot_imu.size(); ++i)
    if (!(w.rec.foot_imu[i].t_s > t0 && w.rec.foot_imu[i].t_s < t0 + 0.3)) {
      imu.push_back(w.rec.foot_imu[i]);
      truth.push_back(w.rec.truth_foot[i]);
    }
  const mfm::pdr::FootTrack track = mfm::pdr::run_foot_ins(imu, mfm::pdr::initial_pose_from_truth(w.rec));
  EXPECT_EQ(track.gaps, 1);
  ASSERT_EQ(track.epochs.size(), imu.size());
  const auto gap_at = std::find_if(track.epochs.begin(), track.epochs.end(), [](const auto& e) { return e.gap; });
  ASSERT_NE(gap_at, track.epochs.end());
  EXPECT_NEAR(gap_at->t_s, t0 + 0.3, 0.01);
  // The covariance inflation shows in the position sigma after the gap.
  const auto before = gap_at - 1;
  EXPECT_GT(gap_at->p_sigma_m.x(), before->p_sigma_m.x() + 0.1);
  const double final_err = (track.epochs.back().p_n_m - truth.back().p_n_m).head<2>().norm();
  const mfm::pdr::FootTrack full = mfm::pdr::run_foot_ins(w.rec.foot_imu, mfm::pdr::initial_pose_from_truth(w.rec));
  const double full_err = (full.epochs.back().p_n_m - w.rec.truth_foot.back().p_n_m).head<2>().norm();
  EXPECT_LT(final_err, full_err + 0.3);
}

// The initial attitude from the first second of standing (levelled from the accelerometer, toe
// yaw given) instead of the truth: the tilt error of the accelerometer bias costs little.
TEST(FootTrack, InitialPoseAtRestFromTheFirstStillSamples) {
  const FootWalk w(3, 21);
  const mfm::pdr::FootInitialPose truth0 = mfm::pdr::initial_pose_from_truth(w.rec);
  double yaw = 0;
  ASSERT_TRUE(mfm::foot_toe_yaw<double>(truth0.C_b_n, &yaw));
  const mfm::pdr::FootInitialPose init = mfm::pdr::initial_pose_at_rest(w.rec.foot_imu, truth0.p_n_m, yaw, 1.0);
  EXPECT_NEAR(init.t_s, 1.0, 0.01);
  const Eigen::AngleAxisd d(init.C_b_n * truth0.C_b_n.transpose());
  EXPECT_LT(d.angle(), 0.01);  // accelerometer bias 0.02 m/s^2 ~ 2 mrad of tilt
  const mfm::pdr::FootTrack track = mfm::pdr::run_foot_ins(w.rec.foot_imu, init);
  EXPECT_GT(track.skipped_before_start, 150);  // the samples of the first second before t - max_gap
  // Compare at the common times: the track starts later, its last sample is the last of the stream.
  const double final_err = (track.epochs.back().p_n_m - w.rec.truth_foot.back().p_n_m).head<2>().norm();
  double walked = 0;
  for (std::size_t i = 1; i < w.rec.truth_foot.size(); ++i)
    walked += (w.rec.truth_foot[i].p_n_m - w.rec.truth_foot[i - 1].p_n_m).head<2>().norm();
  EXPECT_LT(final_err, 0.01 * walked);
  // A moving start is refused.
  std::vector<mfm::io::ImuSample> moving = w.rec.foot_imu;
  for (auto& s : moving) s.gyro_radps.x() += 0.5;
  EXPECT_THROW(mfm::pdr::initial_pose_at_rest(moving, truth0.p_n_m, yaw, 1.0), std::invalid_argument);
}

TEST(FootTrack, RejectsUnusableInputWithAClearMessage) {
  using mfm::pdr::run_foot_ins;
  const mfm::pdr::FootInitialPose init;
  std::vector<mfm::io::ImuSample> imu(10);
  for (std::size_t i = 0; i < imu.size(); ++i) {
    imu[i].t_s = 0.005 * static_cast<double>(i);
    imu[i].acc_mps2 = Eigen::Vector3d(0, 0, 9.80665);
  }
  const auto message = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(no exception)";
  };
  EXPECT_NE(message([&] { run_foot_ins({}, init); }).find("empty"), std::string::npos);
  mfm::pdr::FootInitialPose bad = init;
  bad.C_b_n *= 2.0;
  EXPECT_NE(message([&] { run_foot_ins(imu, bad); }).find("not a rotation"), std::string::npos);
  bad = init;
  bad.p_n_m.x() = std::nan("");
  EXPECT_NE(message([&] { run_foot_ins(imu, bad); }).find("not finite"), std::string::npos);
  bad = init;
  bad.t_s = 10.0;
  EXPECT_NE(message([&] { run_foot_ins(imu, bad); }).find("no foot IMU sample"), std::string::npos);
  mfm::pdr::FootInsOptions opt;
  opt.params.shoe.window = 0;
  EXPECT_NE(message([&] { run_foot_ins(imu, init, opt); }).find("invalid options"), std::string::npos);
  opt = {};
  opt.initial_sigmas.position_m = -1;
  EXPECT_NE(message([&] { run_foot_ins(imu, init, opt); }).find("initial sigmas"), std::string::npos);
  const mfm::io::Recording no_truth;
  EXPECT_NE(message([&] { mfm::pdr::initial_pose_from_truth(no_truth); }).find("truth_foot"), std::string::npos);
  EXPECT_THROW(mfm::pdr::initial_pose_at_rest({}, Eigen::Vector3d::Zero(), 0.0), std::invalid_argument);
  // A well-formed still stream runs: ten samples, all kept, stance after the window filled.
  const mfm::pdr::FootTrack t = run_foot_ins(imu, init);
  EXPECT_EQ(t.epochs.size(), imu.size());
  EXPECT_EQ(t.stance_epochs, 10 - (opt.params.shoe.window - 1));
}

// The measurement of the default scenario's survey walk (mfm_sim scenario --seed 1), for the
// record: run by hand with --gtest_also_run_disabled_tests and MFM_FOOT_SURVEY=<dir>/survey.
TEST(FootTrack, DISABLED_SurveyWalkOfTheDefaultScenario) {
  const char* dir = std::getenv("MFM_FOOT_SURVEY");
  if (!dir) GTEST_SKIP() << "set MFM_FOOT_SURVEY to a simulated survey recording directory";
  const mfm::io::Recording rec = mfm::io::read_recording(dir);
  const mfm::pdr::FootTrack track = mfm::pdr::run_foot_ins(rec.foot_imu, mfm::pdr::initial_pose_from_truth(rec));
  ASSERT_EQ(track.epochs.size(), rec.truth_foot.size());
  double walked = 0, sum2 = 0, max_err = 0;
  for (std::size_t i = 0; i < track.epochs.size(); ++i) {
    if (i > 0) walked += (rec.truth_foot[i].p_n_m - rec.truth_foot[i - 1].p_n_m).head<2>().norm();
    const double e = (track.epochs[i].p_n_m - rec.truth_foot[i].p_n_m).head<2>().norm();
    sum2 += e * e;
    max_err = std::max(max_err, e);
  }
  const double rms = std::sqrt(sum2 / static_cast<double>(track.epochs.size()));
  const double final_err = (track.epochs.back().p_n_m - rec.truth_foot.back().p_n_m).head<2>().norm();
  double y_est = 0, y_true = 0;
  mfm::foot_toe_yaw<double>(track.epochs.back().q_b_n.toRotationMatrix(), &y_est);
  mfm::foot_toe_yaw<double>(rec.truth_foot.back().q_b_n.toRotationMatrix(), &y_true);
  std::printf("walked %.1f m in %.1f s; final %.3f m (%.3f %%), RMS %.3f m (%.3f %%), max %.3f m (%.3f %%); "
              "final heading error %.3f deg; stance fraction %.4f; gaps %ld\n",
              walked, rec.truth_foot.back().t_s - rec.truth_foot.front().t_s, final_err, 100 * final_err / walked, rms,
              100 * rms / walked, max_err, 100 * max_err / walked, mfm::wrap_pi(y_est - y_true) * 180 / 3.141592653589793,
              track.stance_fraction(), track.gaps);
}

}  // namespace
