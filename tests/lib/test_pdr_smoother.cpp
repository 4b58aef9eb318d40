// The landmark smoother (map/pdr_smoother.hpp): a simulated walk with landmarks on its path against
// the truth (smoothed vs raw PDR), a displaced landmark flagged, bad input, and a real IPIN walk held
// to its landmarks.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/frames.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/map/pdr_smoother.hpp"
#include "mfm/map/survey_poses.hpp"
#include "mfm/pdr/pdr_run.hpp"
#include "mfm/sim/scenario.hpp"
#include "test_data.hpp"

namespace {

using namespace mfm;

struct SimCase {
  io::Recording rec;
  double walk_s = 0;
};

/// A simulated test walk with a landmark every `spacing_s` of walking on the phone's true path.
SimCase sim_case(std::uint64_t seed, double spacing_s) {
  SimCase c;
  const sim::World world = sim::default_world(seed);
  sim::Rng rng(seed * 7 + 1);
  const sim::WalkPlan plan = sim::test_route(world.floor, rng);
  const sim::WalkerParams walker = sim::random_walker(rng);
  const sim::Walk walk(plan, walker, rng);
  sim::RecordingSpec spec{"test", &sim::phone_profile("pixel2"), false, {}, 0.05};
  for (double t = 6.0; t < walk.duration_s() - 1.0; t += spacing_s) spec.landmarks_m.push_back(walk.phone(t).p_n_m.head<2>());
  c.rec = sim::simulate_recording(world, walk, spec, rng);
  c.walk_s = walk.duration_s();
  return c;
}

/// RMS horizontal distance of (t, xy) points to the truth.
template <class Epochs>
double rms_to_truth(const Epochs& epochs, const io::Recording& rec) {
  const map::PoseInterpolator truth(rec.truth, 1.0);
  double se = 0;
  std::size_t n = 0;
  for (const auto& e : epochs) {
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    if (truth.at(e.t_s, &p, &q) != map::PoseInterpolator::Status::kOk) continue;
    se += (e.p_n_m.template head<2>() - p.head<2>()).squaredNorm();
    ++n;
  }
  return n ? std::sqrt(se / double(n)) : 1e9;
}

pdr::PdrRunOptions pdr_from_first_landmark(const io::Recording& rec) {
  pdr::PdrRunOptions o;
  o.start_time_s = rec.landmarks.front().t_s;
  o.start_xy_m = rec.landmarks.front().p_n_m;
  return o;
}

// Measured (seed 3, landmarks every 8 s of a 132 s walk; the heading from the simulated phone's raw
// magnetometer is far off): raw PDR RMS 27 m, smoothed 0.58 m, landmark residual RMS 0.31 m, one landmark
// at 0.92 m just over 3 sigma.
TEST(PdrSmoother, SimulatedWalkFarCloserToTruthThanRawPdr) {
  const SimCase c = sim_case(3, 8.0);
  ASSERT_GE(c.rec.landmarks.size(), 10u);
  const pdr::PdrTrack raw = pdr::run_pdr(c.rec, pdr_from_first_landmark(c.rec));
  const map::SmoothedTrack s = map::smooth_pdr(raw, c.rec.landmarks);
  const double rms_raw = rms_to_truth(raw.epochs, c.rec);
  const double rms_s = rms_to_truth(s.epochs, c.rec);
  std::printf("sim: %zu landmarks, raw PDR RMS %.2f m, smoothed %.2f m, landmark RMS %.2f m, %zu flagged, "
              "solve %.2f s, covariance %.2f s, sigma mid %.3f m\n",
              c.rec.landmarks.size(), rms_raw, rms_s, s.rms_residual_m, s.flagged.size(), s.solve_s, s.covariance_s,
              s.epochs[s.epochs.size() / 2].sigma_m);
  EXPECT_LT(rms_s, 0.9);
  EXPECT_LT(rms_s, 0.1 * rms_raw);
  EXPECT_LT(s.rms_residual_m, 0.5);
  EXPECT_LE(s.flagged.size(), 1u);
  EXPECT_TRUE(s.covariance_ok);
  ASSERT_EQ(s.epochs.size(), raw.epochs.size());
  for (const auto& e : s.epochs) {
    EXPECT_TRUE(std::isfinite(e.sigma_m));
    EXPECT_LT(e.sigma_m, 1.5);
    EXPECT_NEAR(e.q_b_n.norm(), 1.0, 1e-9);
  }
  // Smoothed heading vs the attitude: the heading of q_b_n is the one reported.
  const auto& mid = s.epochs[s.epochs.size() / 2];
  double psi = 0;
  ASSERT_TRUE(device_heading<double>(mid.q_b_n.toRotationMatrix(), &psi));
  EXPECT_NEAR(wrap_pi(psi - mid.heading_rad), 0.0, 1e-6);
  // Survey poses: time-ordered, one per node.
  const auto poses = map::smoothed_poses(s);
  ASSERT_EQ(poses.size(), s.epochs.size());
  EXPECT_NO_THROW(map::PoseInterpolator(poses, 0.5));
}

// Measured: the displaced landmark keeps a 5.3 m residual (not followed), the track 0.63 m RMS from the truth.
TEST(PdrSmoother, DisplacedLandmarkIsFlaggedNotFollowed) {
  SimCase c = sim_case(3, 8.0);
  ASSERT_GE(c.rec.landmarks.size(), 6u);
  const std::size_t bad = 3;
  const io::Recording clean = c.rec;
  c.rec.landmarks[bad].p_n_m += Eigen::Vector2d(3.0, 4.0);  // 5 m off
  const pdr::PdrTrack raw = pdr::run_pdr(c.rec, pdr_from_first_landmark(c.rec));
  const map::SmoothedTrack s = map::smooth_pdr(raw, c.rec.landmarks);
  EXPECT_LE(s.flagged.size(), 2u) << "landmark RMS " << s.rms_residual_m;
  EXPECT_NE(std::find(s.flagged.begin(), s.flagged.end(), bad), s.flagged.end());
  EXPECT_TRUE(s.landmarks[bad].flagged);
  EXPECT_GT(s.landmarks[bad].residual_m.norm(), 4.0);
  EXPECT_LT(rms_to_truth(s.epochs, clean), 0.9);
}

TEST(PdrSmoother, BadInputIsRejected) {
  const SimCase c = sim_case(3, 8.0);
  const pdr::PdrTrack raw = pdr::run_pdr(c.rec, pdr_from_first_landmark(c.rec));
  std::vector<io::Landmark> one(c.rec.landmarks.begin(), c.rec.landmarks.begin() + 1);
  try {
    map::smooth_pdr(raw, one);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at least 2"), std::string::npos) << e.what();
  }
  std::vector<io::Landmark> late = c.rec.landmarks;
  late.push_back({raw.epochs.back().t_s + 30.0, Eigen::Vector2d(1, 1), 0});
  try {
    map::smooth_pdr(raw, late);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("outside the PDR track"), std::string::npos) << e.what();
  }
  std::vector<io::Landmark> early = c.rec.landmarks;
  early.front().t_s -= 5.0;
  EXPECT_THROW(map::smooth_pdr(raw, early), std::invalid_argument);
  io::Recording none = c.rec;
  none.landmarks.resize(1);
  EXPECT_THROW(map::smooth_recording(none), std::invalid_argument);
  map::SurveyPoseOptions so;
  so.source = map::PoseSource::kLandmarks;
  try {
    map::survey_poses(none, so, "walk7");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("walk7"), std::string::npos) << e.what();
  }
  EXPECT_EQ(map::parse_pose_source("landmarks"), map::PoseSource::kLandmarks);
}

// Real data (floor 0, trial 01, repetition 01): the smoothed track passes within 1.5 m of every
// landmark it does not flag.
TEST(PdrSmoother, RealWalkHeldToItsLandmarks) {
  MFM_REQUIRE_DATA(data, "ipin2023_track3/logs");
  io::GetSensorDataOptions opt;
  opt.origin = {49.46115181, 11.11114911, 0.0};
  const io::Recording rec = io::import_getsensordata(data / "IPIN2023_T3_TrainingTrial01_repetition01.txt.gz", opt);
  ASSERT_GE(rec.landmarks.size(), 10u);
  const auto tic = std::chrono::steady_clock::now();
  const map::SmoothedTrack s = map::smooth_recording(rec);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - tic).count();
  std::printf("IPIN T01 r01: %zu landmarks, RMS residual %.2f m (unflagged %.2f m), %zu flagged, %d iterations, "
              "%.2f s in all\n",
              s.landmarks.size(), s.rms_residual_m, s.rms_residual_unflagged_m, s.flagged.size(), s.iterations, secs);
  EXPECT_LE(s.flagged.size(), 2u);
  for (const auto& l : s.landmarks)
    if (!l.flagged) {
      EXPECT_LT(l.residual_m.norm(), 1.5) << "landmark " << l.index << " at " << l.t_s << " s";
    }
}

}  // namespace
