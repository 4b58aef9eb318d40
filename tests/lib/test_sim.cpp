// Physics of the simulator: field gradients, IMU consistency with the mechanisation, determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "mfm/ins.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/sim/scenario.hpp"
#include "test_data.hpp"

namespace {

using namespace mfm::sim;

TEST(SimField, GradientEqualsNumericalDerivative) {
  const World world = default_world(7);
  Rng rng(3);
  int in_taper = 0;
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d r(rng.uniform(0, 94), rng.uniform(0, 22), rng.uniform(0.8, 1.8));
    Eigen::Matrix3d J;
    world.field.field(r, &J);
    Eigen::Matrix3d Jn;
    const double h = 1e-5;
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d dr = Eigen::Vector3d::Zero();
      dr[c] = h;
      Jn.col(c) = (world.field.field(r + dr) - world.field.field(r - dr)) / (2 * h);
    }
    EXPECT_LT((J - Jn).cwiseAbs().maxCoeff(), 1e-5 * (1 + J.cwiseAbs().maxCoeff())) << r.transpose();
    ++in_taper;
  }
  EXPECT_EQ(in_taper, 200);
}

TEST(SimField, DipoleFieldIsTheTextbookOne) {
  // On the axis of a dipole m = 10 A m^2 along z, at 1 m: B = (mu0/4pi) 2 m / r^3 = 2 uT along z;
  // on the equator: -1 uT.
  Eigen::Matrix3d J;
  const Eigen::Vector3d m(0, 0, 10);
  EXPECT_NEAR((dipole_field(m, {0, 0, 1}, &J) - Eigen::Vector3d(0, 0, 2)).norm(), 0, 1e-12);
  EXPECT_NEAR((dipole_field(m, {1, 0, 0}, &J) - Eigen::Vector3d(0, 0, -1)).norm(), 0, 1e-12);
  // Magnetostatic field outside sources: curl-free and divergence-free, so J is symmetric and traceless.
  dipole_field(Eigen::Vector3d(3, -2, 5), {0.7, -1.1, 0.4}, &J);
  EXPECT_NEAR(J.trace(), 0, 1e-9);
  EXPECT_NEAR((J - J.transpose()).norm(), 0, 1e-9);
}

// A phone without errors: no noise, bias, scale error or timestamp jitter.
PhoneProfile ideal_phone() {
  PhoneProfile p = phone_profile("pixel2");
  p.imu.gyro_noise_dps_rthz = p.imu.gyro_bias_dps = p.imu.gyro_bias_walk_dph_rths = p.imu.gyro_scale = 0;
  p.imu.acc_noise_ug_rthz = p.imu.acc_bias_mps2 = p.imu.acc_bias_walk_mps2_rths = p.imu.acc_scale = 0;
  p.imu.time_jitter_s = 0;
  p.mag_noise_uT = 0;
  p.mag_quantum_uT = 0;
  return p;
}

// Position error after integrating a noise-free simulated phone IMU at `rate_hz` with the library's
// mechanisation (Eq. 8) for 60 s of walking (turns, speed changes, a stop, the phone swaying in
// the reading pose), from the true state 10 s after the first step.
struct IntegrationResult {
  double max_err_m = 0, walked_m = 0, att_err_rad = 0, span_s = 0;
};
IntegrationResult integrate_ideal_imu(double rate_hz) {
  const World world = default_world(5);
  Rng rng(11);
  WalkPlan plan = test_route(world.floor, rng);
  const Walk walk(plan, random_walker(rng), rng);
  PhoneProfile phone = ideal_phone();
  phone.imu.rate_hz = rate_hz;
  RecordingSpec spec{"test", &phone, false, {}, 0.0};
  const mfm::io::Recording rec = simulate_recording(world, walk, spec, rng);
  IntegrationResult r;
  if (rec.acc_mps2.size() != rec.truth.size()) return r;
  std::size_t k0 = 0;
  while (rec.truth[k0].t_s < plan.stand_start_s + 10.0) ++k0;
  const double t0 = rec.truth[k0].t_s;
  mfm::InsStated s;
  s.p_n_m = rec.truth[k0].p_n_m;
  s.C_b_n = rec.truth[k0].q_b_n.toRotationMatrix();
  s.v_n_mps = walk.phone(t0).v_n_mps;
  std::size_t k = k0;
  for (; k + 1 < rec.truth.size() && rec.truth[k + 1].t_s <= t0 + 60.0; ++k) {
    const double dt = rec.acc_mps2[k + 1].t_s - rec.acc_mps2[k].t_s;
    mfm::ins_step<double>(s, rec.gyro_radps[k].v, rec.acc_mps2[k].v, rec.gyro_radps[k + 1].v, rec.acc_mps2[k + 1].v, dt);
    r.max_err_m = std::max(r.max_err_m, (s.p_n_m - rec.truth[k + 1].p_n_m).norm());
    r.walked_m += (rec.truth[k + 1].p_n_m - rec.truth[k].p_n_m).head<2>().norm();
  }
  r.span_s = rec.truth[k].t_s - t0;
  r.att_err_rad = Eigen::AngleAxisd(s.C_b_n.transpose() * rec.truth[k].q_b_n.toRotationMatrix()).angle();
  return r;
}

// The simulated IMU is the exact derivative of the simulated truth: integrated finely enough it
// reproduces the path to a centimetre over a minute, and the error falls as the square of the
// sampling interval (the mechanisation is second order), so no inconsistency is hiding below it.
TEST(SimImu, NoiseFreePhoneImuIntegratesToTheTruePath) {
  const IntegrationResult fine = integrate_ideal_imu(1000.0);
  EXPECT_GT(fine.span_s, 59.9);
  EXPECT_GT(fine.walked_m, 40.0);
  EXPECT_LT(fine.max_err_m, 0.01) << "over " << fine.walked_m << " m";
  EXPECT_LT(fine.att_err_rad, 1e-5);
  const IntegrationResult r100 = integrate_ideal_imu(100.0), r200 = integrate_ideal_imu(200.0);
  const double order = std::log2(r100.max_err_m / r200.max_err_m);
  EXPECT_GT(order, 1.7) << "100 Hz: " << r100.max_err_m << " m, 200 Hz: " << r200.max_err_m << " m";
  EXPECT_LT(order, 2.3);
  std::cout << "[ mechanisation ] 60 s of walking, noise-free IMU: max position error " << r100.max_err_m
            << " m at 100 Hz, " << r200.max_err_m << " m at 200 Hz, " << fine.max_err_m << " m at 1 kHz\n";
}

TEST(SimImu, FootIsAtRestInStanceAndMovesInSwing) {
  const World world = default_world(5);
  Rng rng(12);
  const Walk walk(test_route(world.floor, rng), random_walker(rng), rng);
  int stance = 0, swing = 0;
  for (double t = 10; t < 40; t += 0.005) {
    const Kinematics k = walk.foot(t);
    if (walk.foot_in_stance(t)) {
      ++stance;
      EXPECT_LT(k.v_n_mps.norm(), 1e-6);
    } else {
      ++swing;
    }
  }
  // About 60 % stance while walking (the walk includes a stop, where the foot also rests).
  EXPECT_GT(stance, swing);
  EXPECT_GT(swing, 1000);
  // The phone moves relative to the foot through the gait cycle: their horizontal distance varies.
  double dmin = 1e9, dmax = 0;
  for (double t = 15; t < 20; t += 0.01) {
    const double d = (walk.phone(t).p_n_m - walk.foot(t).p_n_m).head<2>().norm();
    dmin = std::min(dmin, d);
    dmax = std::max(dmax, d);
  }
  EXPECT_GT(dmax - dmin, 0.3);
}

TEST(SimImu, RestingPhoneMeasuresGravityReaction) {
  const World world = default_world(5);
  Rng rng(13);
  WalkPlan plan = test_route(world.floor, rng);
  const Walk walk(plan, random_walker(rng), rng);
  const Kinematics k = walk.phone(1.0);  // standing still before the first step
  const Eigen::Vector3d f_b = k.C_b_n.transpose() * (k.a_n_mps2 + Eigen::Vector3d(0, 0, 9.80665));
  EXPECT_NEAR(f_b.norm(), 9.80665, 0.05);  // only the slow pitch drift accelerates it
  EXPECT_GT(f_b.y(), 4.0);                 // reading pose: gravity reaction along +y and +z
  EXPECT_GT(f_b.z(), 4.0);
}

// Walkers keep clear of the steel: along the survey and all 16 default test walks the phone never
// comes within 0.3 m of a field source (a column centre 0.35 m inside a wall), and stays inside the floor.
TEST(SimScenario, WalksKeepClearOfSourcesAndInsideTheFloor) {
  const World world = default_world(1);
  ScenarioOptions opt;
  std::vector<WalkPlan> plans;
  plans.push_back(survey_route(world.floor).plan);
  for (std::size_t i = 0; i < opt.test_phones.size(); ++i)
    for (int k = 0; k < opt.tests_per_phone; ++k) {
      Rng r = Rng::stream(opt.seed, 1000 + i * 100 + static_cast<std::uint64_t>(k));
      plans.push_back(test_route(world.floor, r));
    }
  // Only sources between 0.3 m and 2.9 m high (columns, radiators) can come near a phone held at
  // 1.1-1.5 m; the slabs are a metre away by construction.
  std::vector<Eigen::Vector3d> near;
  for (const auto& d : world.field.dipoles())
    if (d.p_n_m.z() > 0.3 && d.p_n_m.z() < 2.9) near.push_back(d.p_n_m);
  ASSERT_GT(near.size(), 100u);
  double closest = 1e9;
  Rng rng(2);
  for (const auto& plan : plans) {
    const Walk walk(plan, random_walker(rng), rng);
    for (double t = 0; t < walk.duration_s(); t += 0.1) {
      const Eigen::Vector3d p = walk.phone(t).p_n_m;
      EXPECT_GT(p.z(), 1.0);
      EXPECT_TRUE(world.floor.outline.contains(p.head<2>(), 0.3)) << p.transpose();
      for (const auto& d : near) closest = std::min(closest, (d - p).norm());
    }
  }
  EXPECT_GT(closest, 0.3);
}

std::string slurp(const std::filesystem::path& p) { return mfm::io::read_text_file(p); }

TEST(SimScenario, SameSeedSameBytesAndAllRecordingsRead) {
  const auto dir = mfm::test::scratch_dir("sim_determinism");
  ScenarioOptions opt;
  opt.seed = 42;
  opt.test_phones = {"pixel2", "mi8"};
  opt.tests_per_phone = 1;
  opt.include_survey = false;  // the survey's determinism is checked below on a short walk
  write_scenario(opt, dir / "a", false, {});
  write_scenario(opt, dir / "b", false, {});
  for (const char* f : {"tests/mi8_walk1/mag.csv", "tests/mi8_walk1/gyro.csv", "tests/pixel2_walk1/truth.csv",
                        "scenario.json", "tests/pixel2_walk1/meta.json", "truth_map.json"})
    EXPECT_EQ(slurp(dir / "a" / f), slurp(dir / "b" / f)) << f;
  const auto test = mfm::io::read_recording(dir / "a" / "tests" / "mi8_walk1");
  EXPECT_TRUE(test.foot_imu.empty());
  EXPECT_FALSE(test.truth.empty());
  EXPECT_EQ(test.truth_field_n_uT.size(), test.mag_uT.size());
  EXPECT_FALSE(std::filesystem::exists(dir / "a" / "survey"));
  ScenarioOptions other = opt;
  other.seed = 43;
  write_scenario(other, dir / "c", false, {});
  EXPECT_NE(slurp(dir / "a" / "tests/mi8_walk1/mag.csv"), slurp(dir / "c" / "tests/mi8_walk1/mag.csv"));
  // A survey-type recording (foot IMU, control points) of the start of the survey route, twice.
  const World world = default_world(42);
  SurveyRoute route = survey_route(world.floor);
  route.plan.waypoints_m.resize(12);
  std::string first;
  for (int k = 0; k < 2; ++k) {
    Rng rng(7);
    const Walk walk(route.plan, random_walker(rng), rng);
    RecordingSpec spec{"survey", &phone_profile("pixel2"), true, route.control_points_m, 0.05};
    spec.landmarks_m.resize(3);
    const auto rec = simulate_recording(world, walk, spec, rng);
    mfm::io::write_recording(rec, dir / ("survey" + std::to_string(k)), false);
    const std::string foot = slurp(dir / ("survey" + std::to_string(k)) / "foot_imu.csv");
    if (k == 0) first = foot;
    else EXPECT_EQ(first, foot);
    const auto back = mfm::io::read_recording(dir / ("survey" + std::to_string(k)));
    EXPECT_NEAR(mfm::io::median_rate_hz(mfm::io::times_of(back.foot_imu)), 200.0, 1.0);
    EXPECT_EQ(back.landmarks.size(), 3u);
  }
}

// The default survey has as many control points as the paper's (19) and covers the floor.
// The world and the walks of a seed are the same whatever compiles them: every random draw has its
// own statement, none is an argument or operand beside another (whose order of evaluation is the
// compiler's). GCC and clang (the sanitizer stage) both check these values, taken from GCC 12 on
// x86-64: the true field at three points of seed 1's floor, and the start of a test route.
TEST(SimScenario, ASeedsWorldDoesNotDependOnTheCompiler) {
  const World world = default_world(1);
  const Eigen::Vector3d points[] = {{10.0, 11.0, 1.3}, {47.5, 3.0, 1.1}, {80.2, 18.4, 1.4}};
  const double expected_uT[3][3] = {{0.667449825, 19.587115835, -31.946287681},
                                     {-1.167433992, 19.551063541, -39.284532448},
                                     {1.493178133, 17.167416818, -26.340268167}};
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d b = world.field.field(points[i]);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(b[k], expected_uT[i][k], 1e-6) << "point " << i << " component " << k;
  }
  Rng rng(14);
  const WalkPlan plan = test_route(world.floor, rng);
  ASSERT_GE(plan.waypoints_m.size(), 2u);
  EXPECT_NEAR(plan.waypoints_m[0].x(), 67.207600146, 1e-8);
  EXPECT_NEAR(plan.waypoints_m[0].y(), 10.654633565, 1e-8);
  EXPECT_NEAR(plan.waypoints_m.back().x(), 87.379649977, 1e-8);
}

TEST(SimScenario, SurveyRouteHas19ControlPointsAndLanesAtMost2mApart) {
  const World world = default_world(1);
  const SurveyRoute r = survey_route(world.floor);
  EXPECT_EQ(r.control_points_m.size(), 19u);
  // Every point of every room is within 1.0 m of a lane (lanes <= 1.8 m apart, 1 m wall margin).
  double worst = 0;
  for (const Room& room : world.floor.rooms)
    for (double y = room.area.y0_m + 1.0; y <= room.area.y1_m - 1.0; y += 0.25) {
      double best = 1e9;
      for (std::size_t i = 0; i + 1 < r.plan.waypoints_m.size(); ++i) {
        const Eigen::Vector2d a = r.plan.waypoints_m[i], b = r.plan.waypoints_m[i + 1];
        const Eigen::Vector2d p(room.area.centre().x(), y);
        const double t = std::clamp((p - a).dot(b - a) / std::max(1e-9, (b - a).squaredNorm()), 0.0, 1.0);
        best = std::min(best, (a + t * (b - a) - p).norm());
      }
      worst = std::max(worst, best);
    }
  EXPECT_LE(worst, 1.0);
}

}  // namespace
