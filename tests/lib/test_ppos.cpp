// P-POS survey poses (map/ppos.hpp): the foot INS held to control points by the Ceres smoother and
// carried to the phone, on a simulated survey-like walk with a foot IMU and control points; a
// displaced control point is flagged; unusable input is refused naming the recording. With
// MFM_PPOS_RECORDING=DIR, Ppos.MeasureOnRecording reports the errors on that recording (e.g. the
// default scenario's survey) against its truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/frames.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/map/ppos.hpp"
#include "mfm/map/survey_poses.hpp"
#include "mfm/sim/scenario.hpp"

namespace {

using namespace mfm::sim;

/// A test route (corridor, two room loops, a stop: ~2 min) with the foot IMU and control points on
/// the phone's true path every `every_s` seconds (and at the start and end of walking).
struct PposWalk {
  World world;
  Rng rng;
  WalkPlan plan;
  Walk walk;
  mfm::io::Recording rec;
  PposWalk(std::uint64_t world_seed, std::uint64_t walk_seed, double every_s)
      : world(default_world(world_seed)), rng(walk_seed), plan(test_route(world.floor, rng)),
        walk(plan, random_walker(rng), rng), rec(record(every_s)) {}
  mfm::io::Recording record(double every_s) {
    std::vector<Eigen::Vector2d> cps;
    const double t0 = plan.stand_start_s + 2.0, t1 = walk.duration_s() - plan.stand_end_s - 2.0;
    for (double t = t0; t <= t1; t += every_s) cps.push_back(walk.phone(t).p_n_m.head<2>());
    RecordingSpec spec{"survey", &phone_profile("pixel2"), true, cps, 0.05};
    return simulate_recording(world, walk, spec, rng);
  }
};

struct PoseErrors {
  std::size_t n = 0;
  double rms_m = 0, max_m = 0, heading_rms_deg = 0, heading_max_deg = 0, tilt_rms_deg = 0;
};

/// Errors of poses against the recording's truth (interpolated at the pose times).
PoseErrors evaluate(const std::vector<mfm::io::PoseSample>& poses, const mfm::io::Recording& rec) {
  const mfm::map::PoseInterpolator truth(rec.truth, 0.1);
  PoseErrors e;
  double s2 = 0, h2 = 0, t2 = 0;
  for (const auto& p : poses) {
    Eigen::Vector3d pt;
    Eigen::Quaterniond qt;
    if (truth.at(p.t_s, &pt, &qt) != mfm::map::PoseInterpolator::Status::kOk) continue;
    const double d = (p.p_n_m - pt).head<2>().norm();
    double psi = 0, psi_t = 0;
    const Eigen::Matrix3d C = p.q_b_n.toRotationMatrix(), Ct = qt.toRotationMatrix();
    if (!mfm::device_heading<double>(C, &psi) || !mfm::device_heading<double>(Ct, &psi_t)) continue;
    const double dh = std::abs(mfm::wrap_pi(psi - psi_t)) * 180.0 / 3.141592653589793;
    const double tilt = std::acos(std::clamp(C.row(2).dot(Ct.row(2)), -1.0, 1.0)) * 180.0 / 3.141592653589793;
    s2 += d * d;
    h2 += dh * dh;
    t2 += tilt * tilt;
    e.max_m = std::max(e.max_m, d);
    e.heading_max_deg = std::max(e.heading_max_deg, dh);
    ++e.n;
  }
  if (e.n) {
    e.rms_m = std::sqrt(s2 / double(e.n));
    e.heading_rms_deg = std::sqrt(h2 / double(e.n));
    e.tilt_rms_deg = std::sqrt(t2 / double(e.n));
  }
  return e;
}

void print(const char* what, const mfm::map::PposResult& r, const PoseErrors& e) {
  std::printf("[ info     ] %s: %zu poses, %zu nodes, %zu control points (%ld flagged), lever (%.3f, %.3f) +- (%.3f, %.3f) m, "
              "toe-out %.2f deg, %d iterations\n",
              what, r.poses.size(), r.nodes.size(), r.control_points.size(), r.flagged_control_points(), r.lever_m.x(),
              r.lever_m.y(), r.lever_sigma_m.x(), r.lever_sigma_m.y(), r.toe_out_rad * 180 / 3.141592653589793, r.iterations);
  std::printf("[ info     ] position RMS %.3f m, max %.3f m; heading RMS %.2f deg, max %.2f deg; tilt RMS %.2f deg\n",
              e.rms_m, e.max_m, e.heading_rms_deg, e.heading_max_deg, e.tilt_rms_deg);
  double smax = 0, hmax = 0;
  for (std::size_t i = 0; i < r.sigma_m.size(); ++i) {
    smax = std::max(smax, r.sigma_m[i]);
    hmax = std::max(hmax, r.heading_sigma_rad[i]);
  }
  std::printf("[ info     ] largest sigma: position %.3f m, heading %.3f deg\n", smax, hmax * 180 / 3.141592653589793);
  for (const auto& c : r.control_points)
    if (c.flagged)
      std::printf("[ info     ] flagged control point at t = %.2f s (%.2f, %.2f): residual %.2f m\n", c.t_s, c.p_n_m.x(),
                  c.p_n_m.y(), c.residual_m.norm());
}

// Control points every 25 s on a ~2 min walk. The phone positions follow the truth within a few
// decimetres and the heading within a few degrees; no control point is flagged.
// Measured: position RMS 0.145 m, max 0.50 m; heading RMS 1.52 deg, max 3.2 deg (3.35 deg RMS when
// the phone's heading correction was taken at the nodes only: the hand's yaw sway aliased).
TEST(Ppos, SimulatedWalkFollowsThePhoneTruth) {
  const PposWalk w(2, 31, 25.0);
  const mfm::map::PposResult r = mfm::map::ppos_poses(w.rec, {}, "walk");
  const PoseErrors e = evaluate(r.poses, w.rec);
  print("walk", r, e);
  ASSERT_GT(e.n, 1000u);
  EXPECT_LT(e.rms_m, 0.25);
  EXPECT_LT(e.max_m, 0.8);
  EXPECT_LT(e.heading_rms_deg, 3.0);
  EXPECT_EQ(r.flagged_control_points(), 0);
  EXPECT_TRUE(r.covariance_ok);
  ASSERT_EQ(r.sigma_m.size(), r.poses.size());
  for (std::size_t i = 1; i < r.poses.size(); ++i) ASSERT_GT(r.poses[i].t_s, r.poses[i - 1].t_s);
}

// One control point moved by 2 m (6.7 sigma): it is flagged, the others are not, and the track
// stays close to the truth (the robust loss). Measured: residual 1.95 m, position RMS 0.160 m.
TEST(Ppos, DisplacedControlPointIsFlagged) {
  PposWalk w(2, 31, 25.0);
  ASSERT_GE(w.rec.landmarks.size(), 4u);
  const std::size_t j = w.rec.landmarks.size() / 2;
  w.rec.landmarks[j].p_n_m += Eigen::Vector2d(1.2, -1.6);
  const mfm::map::PposResult r = mfm::map::ppos_poses(w.rec, {}, "walk");
  const PoseErrors e = evaluate(r.poses, w.rec);
  print("displaced", r, e);
  ASSERT_EQ(r.control_points.size(), w.rec.landmarks.size());
  EXPECT_EQ(r.flagged_control_points(), 1);
  EXPECT_TRUE(r.control_points[j].flagged);
  EXPECT_LT(e.rms_m, 0.3);
}

// The survey-pose entry point picks P-POS for a recording with a foot IMU and control points, and
// reports the control points, the flagged one (time, point, residual) and the pose sigmas.
TEST(Ppos, AutoSourceReportsControlPointsAndSigmas) {
  PposWalk w(2, 31, 25.0);
  const std::size_t j = w.rec.landmarks.size() / 2;
  w.rec.landmarks[j].p_n_m += Eigen::Vector2d(1.2, -1.6);
  mfm::map::SurveyPoseOptions o;  // kAuto
  mfm::map::SurveyPoseReport rep;
  const auto poses = mfm::map::survey_poses(w.rec, o, "walk", &rep);
  EXPECT_EQ(rep.source, mfm::map::PoseSource::kFoot);
  EXPECT_GT(poses.size(), 1000u);
  EXPECT_EQ(rep.control_points, w.rec.landmarks.size());
  ASSERT_EQ(rep.flagged.size(), 1u);
  EXPECT_EQ(rep.flagged[0].t_s, w.rec.landmarks[j].t_s);
  EXPECT_GT(rep.flagged[0].residual_m, 1.0);
  EXPECT_TRUE(std::isfinite(rep.residual_rms_m));
  EXPECT_GT(rep.sigma_median_m, 0.0);
  EXPECT_LE(rep.sigma_median_m, rep.sigma_max_m);
  EXPECT_LT(rep.sigma_max_m, 1.0);
  EXPECT_GT(rep.heading_sigma_median_rad, 0.0);
  EXPECT_LE(rep.heading_sigma_median_rad, rep.heading_sigma_max_rad);
  // Without the foot IMU the same recording falls back to the landmarks.
  w.rec.foot_imu.clear();
  EXPECT_EQ(mfm::map::resolve_pose_source(w.rec, mfm::map::PoseSource::kAuto, "walk"), mfm::map::PoseSource::kLandmarks);
}

TEST(Ppos, RefusesUnusableInputNamingTheRecording) {
  PposWalk w(2, 31, 40.0);
  mfm::io::Recording no_foot = w.rec;
  no_foot.foot_imu.clear();
  mfm::map::SurveyPoseOptions o;
  o.source = mfm::map::PoseSource::kFoot;
  EXPECT_EQ(mfm::map::parse_pose_source("foot"), mfm::map::PoseSource::kFoot);
  try {
    mfm::map::survey_poses(no_foot, o, "survey07");
    FAIL() << "no foot IMU accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("survey07"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("foot IMU"), std::string::npos) << e.what();
  }
  mfm::io::Recording one_cp = w.rec;
  one_cp.landmarks.resize(1);
  try {
    mfm::map::ppos_poses(one_cp, {}, "survey08");
    FAIL() << "one control point accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("survey08"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("control points"), std::string::npos) << e.what();
  }
  mfm::map::PposOptions bad;
  bad.control_sigma_m = 0;
  EXPECT_THROW(mfm::map::ppos_poses(w.rec, bad, "survey09"), std::invalid_argument);
}

// Measurement on a recording directory given by MFM_PPOS_RECORDING (skipped without it).
TEST(Ppos, MeasureOnRecording) {
  const char* dir = std::getenv("MFM_PPOS_RECORDING");
  if (!dir || !*dir) GTEST_SKIP() << "set MFM_PPOS_RECORDING=DIR to measure P-POS on a recording";
  const mfm::io::Recording rec = mfm::io::read_recording(dir);
  mfm::map::PposOptions o;  // tuning overrides
  if (const char* v = std::getenv("MFM_PPOS_HEADING_WALK")) o.heading_walk_radprs = std::atof(v);
  if (const char* v = std::getenv("MFM_PPOS_STRIDE_SIGMA")) o.stride_sigma_m = std::atof(v);
  if (const char* v = std::getenv("MFM_PPOS_STRIDE_REL")) o.stride_sigma_rel = std::atof(v);
  const mfm::map::PposResult r = mfm::map::ppos_poses(rec, o, dir);
  print(dir, r, evaluate(r.poses, rec));
}

}  // namespace
