// Magnetometer bias of simulated survey recordings (Eqs. 1-5 through calibrate_recording_bias), and
// maps built from them (build_map) against the simulator's true field.
//
// Measured before the tolerances were set (test_route walks, truth poses, seeds 1-12 of this file's
// simulate()): with the mean true up component as the vertical reference, |b_est - b_true| was
// 0.36-1.69 uT (median 0.9) for the pixel2 profile and 0.11-0.86 uT (median 0.36) for the same
// phone without soft iron, against true hard-iron biases of 11.7-27.6 uT. The difference is the
// soft-iron error the model of Eqs. 1-5 does not have: m = S C_n_b B + h with S = I + E, E ~ 2 %
// per entry, adds E * mean(B_b) ~ 0.02 * 27 uT * sqrt(3) ~ 1 uT of bias-like error; the rest is
// field anomaly correlated with heading, bounded by error_gain * residual (the walk's anomalies are
// ~5 uT rms). The map against the true field at the phone's mean height: per-component RMS
// 0.25-0.78 uT over the same 12 walks.
// Without a reference the walk is not observable (conditioning 3e-4 to 1.1e-3): the phone is held
// in one reading pose and only turned about the vertical.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/eval/map_diff.hpp"
#include "mfm/map/build_map.hpp"
#include "mfm/map/survey_bias.hpp"
#include "mfm/sim/scenario.hpp"

namespace {

using namespace mfm::sim;

struct SimulatedWalk {
  World world;
  mfm::io::Recording rec;
  Eigen::Vector3d true_bias_b_uT = Eigen::Vector3d::Zero();  // from the provenance
  double mean_true_up_uT = 0;  // mean up component of the true field at the magnetometer samples
  double mean_height_m = 0;    // mean height of the phone
};

SimulatedWalk simulate(std::uint64_t seed, const PhoneProfile& phone) {
  SimulatedWalk s{default_world(seed), {}, Eigen::Vector3d::Zero(), 0, 0};
  Rng rng(seed * 7 + 1);
  const WalkPlan plan = test_route(s.world.floor, rng);
  const Walk walk(plan, random_walker(rng), rng);
  const RecordingSpec spec{"survey", &phone, false, {}, 0.05};
  s.rec = simulate_recording(s.world, walk, spec, rng);
  // simulate_recording() writes the drawn hard-iron bias to provenance.mag_hard_iron_uT.
  const auto prov = nlohmann::json::parse(s.rec.meta.provenance_json);
  for (std::size_t k = 0; k < 3; ++k) s.true_bias_b_uT[static_cast<Eigen::Index>(k)] = prov.at("mag_hard_iron_uT").at(k).get<double>();
  for (const auto& f : s.rec.truth_field_n_uT) s.mean_true_up_uT += f.v.z();
  s.mean_true_up_uT /= static_cast<double>(s.rec.truth_field_n_uT.size());
  for (const auto& p : s.rec.truth) s.mean_height_m += p.p_n_m.z();
  s.mean_height_m /= static_cast<double>(s.rec.truth.size());
  return s;
}

mfm::map::RecordingBiasOptions vertical_reference(double up_uT) {
  mfm::map::RecordingBiasOptions o;
  o.calibration.reference = mfm::MagReference::kVertical;
  o.calibration.vertical_n_uT = up_uT;
  return o;
}

TEST(SurveyBias, VerticalReferenceRecoversHardIron) {
  PhoneProfile no_soft_iron = phone_profile("pixel2");
  no_soft_iron.soft_iron = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    for (const bool soft : {true, false}) {
      const SimulatedWalk s = simulate(seed, soft ? phone_profile("pixel2") : no_soft_iron);
      ASSERT_GT(s.true_bias_b_uT.norm(), 5.0);
      const auto b = mfm::map::calibrate_recording_bias(s.rec.truth, s.rec.mag_uT, vertical_reference(s.mean_true_up_uT));
      EXPECT_TRUE(b.calibration.observable) << "seed " << seed;
      EXPECT_LE(b.skipped, 2u);  // timestamp jitter can put the last sample past the last pose
      EXPECT_EQ(b.calibration.samples + b.skipped, s.rec.mag_uT.size());
      // Worst of 12 measured walks: 1.69 uT (pixel2), 0.86 uT (no soft iron); see the file comment.
      const double tol = soft ? 2.5 : 1.2;
      EXPECT_LT((b.calibration.bias_b_uT - s.true_bias_b_uT).norm(), tol)
          << "seed " << seed << (soft ? " pixel2" : " no soft iron") << ": estimated " << b.calibration.bias_b_uT.transpose()
          << ", true " << s.true_bias_b_uT.transpose();
      EXPECT_NE(mfm::map::describe_bias_verdict(b.calibration).find("observable ("), std::string::npos);
    }
  }
}

TEST(SurveyBias, HandheldWalkWithoutReferenceIsNotObservable) {
  const SimulatedWalk s = simulate(1, phone_profile("pixel2"));
  const auto b = mfm::map::calibrate_recording_bias(s.rec.truth, s.rec.mag_uT);
  EXPECT_FALSE(b.calibration.observable);
  EXPECT_LT(b.calibration.conditioning, 0.01);
  // The weak mode: the field along up against the bias along the body's (nearly fixed) up direction,
  // which in the reading pose lies in the body's y-z plane.
  EXPECT_GT(std::abs(b.calibration.weak_field_n.z()), 0.95);
  EXPECT_LT(std::abs(b.calibration.weak_bias_b.x()), 0.2);
  EXPECT_NE(mfm::map::describe_bias_verdict(b.calibration).find("NOT OBSERVABLE"), std::string::npos);
}

TEST(SurveyBias, BadInput) {
  std::vector<mfm::io::PoseSample> poses(2);
  poses[1].t_s = 0.2;  // within the default largest gap (0.5 s)
  std::vector<mfm::io::Vec3Sample> mag(1);
  mag[0].t_s = 5.0;
  mag[0].v = Eigen::Vector3d(1, 2, 3);
  EXPECT_THROW(mfm::map::calibrate_recording_bias(poses, mag), std::invalid_argument);  // nothing in the span
  mag[0].t_s = 0.1;
  mag[0].v.x() = std::nan("");
  EXPECT_THROW(mfm::map::calibrate_recording_bias(poses, mag), std::invalid_argument);
  mag[0].v.x() = 1;
  EXPECT_THROW(mfm::map::calibrate_recording_bias({poses[0]}, mag), std::invalid_argument);
  try {
    const auto b = mfm::map::calibrate_recording_bias(poses, mag);
    EXPECT_EQ(b.calibration.samples, 1u);
    EXPECT_FALSE(b.calibration.observable);  // one attitude
  } catch (const std::exception& e) {
    ADD_FAILURE() << e.what();
  }
}

TEST(BuildMap, SimulatedWalkMatchesTrueField) {
  const SimulatedWalk s = simulate(1, phone_profile("pixel2"));
  auto true_field = [&](const Eigen::Vector2d& p) {
    return s.world.field.field(Eigen::Vector3d(p.x(), p.y(), s.mean_height_m));
  };
  mfm::map::BuildMapOptions o;
  o.poses.source = mfm::map::PoseSource::kTruth;
  o.bias_options = vertical_reference(s.mean_true_up_uT);
  mfm::map::BuildMapReport rep;
  const auto m = mfm::map::build_map({{"walk1", s.rec}}, o, &rep);
  ASSERT_EQ(rep.recordings.size(), 1u);
  EXPECT_EQ(rep.recordings[0].field_samples + rep.recordings[0].skipped_outside_span, s.rec.mag_uT.size());
  EXPECT_LE(rep.recordings[0].skipped_outside_span, 2u);
  EXPECT_EQ(rep.recordings[0].skipped_in_gap, 0u);
  EXPECT_EQ(rep.field_samples, rep.recordings[0].field_samples);
  ASSERT_TRUE(rep.recordings[0].calibration.has_value());
  EXPECT_TRUE(rep.recordings[0].calibration->observable);
  ASSERT_EQ(m.meta.biases.size(), 1u);
  EXPECT_EQ(m.meta.biases[0].recording, "walk1");
  EXPECT_EQ(m.meta.biases[0].bias_b_uT, rep.recordings[0].bias_b_uT);
  EXPECT_EQ(m.meta.creation.interpolation_radius_m, 1.0);
  EXPECT_EQ(rep.cells.total_cells, m.cell_count());
  EXPECT_EQ(rep.cells.measured_cells + rep.cells.interpolated_cells, m.valid_cell_count());
  EXPECT_GT(rep.cells.interpolated_cells, 0);

  const auto d = mfm::eval::compare_map_to_field(m, true_field);
  EXPECT_EQ(d.common_cells, static_cast<std::size_t>(m.valid_cell_count()));
  // Measured 0.32-0.47 uT on this walk, <= 0.78 uT on 12 walks (file comment).
  for (const auto* st : {&d.east, &d.north, &d.up, &d.magnitude}) EXPECT_LT(st->rms, 1.0);

  // The same walk without the bias: the map is off by the rotated bias (tens of uT).
  o.bias = mfm::map::BiasMode::kZero;
  const auto m0 = mfm::map::build_map({{"walk1", s.rec}}, o, &rep);
  EXPECT_EQ(m0.meta.biases[0].bias_b_uT, Eigen::Vector3d::Zero());
  const auto d0 = mfm::eval::compare_map_to_field(m0, true_field);
  EXPECT_GT(d0.magnitude.rms, 5.0);
}

// The overlap calibration: three copies of one walk whose magnetometers read it with different
// body-frame offsets (mean zero) get those offsets back, and their map is the map of the walk.
TEST(BuildMap, OverlapCalibrationFindsEachRecordingsOffset) {
  const SimulatedWalk s = simulate(1, phone_profile("pixel2"));
  const Eigen::Vector3d d[3] = {{2, -3, 1}, {-1, 2, 0.5}, {-1, 1, -1.5}};
  std::vector<mfm::map::SurveyRecording> recs;
  for (int r = 0; r < 3; ++r) {
    mfm::io::Recording rec = s.rec;
    for (auto& m : rec.mag_uT) m.v += d[r];
    recs.push_back({"copy" + std::to_string(r), rec});
  }
  mfm::map::BuildMapOptions o;
  o.poses.source = mfm::map::PoseSource::kTruth;
  o.bias = mfm::map::BiasMode::kOverlap;
  mfm::map::BuildMapReport rep;
  const auto m = mfm::map::build_map(recs, o, &rep);
  ASSERT_EQ(rep.recordings.size(), 3u);
  for (int r = 0; r < 3; ++r) {
    // Not exact: a cell mean averages the offset turned by several attitudes (1e-3 uT here).
    EXPECT_LT((rep.recordings[r].bias_b_uT - d[r]).norm(), 0.01) << r << ": " << rep.recordings[r].bias_b_uT.transpose();
    EXPECT_GT(rep.recordings[r].overlap_samples, rep.recordings[r].field_samples / 5);  // a bilinear lookup on a lone track
    EXPECT_NE(rep.recordings[r].bias_verdict.find("overlap: "), std::string::npos);
    EXPECT_EQ(m.meta.biases[static_cast<std::size_t>(r)].bias_b_uT, rep.recordings[r].bias_b_uT);
  }
  // The same walk once, taken as calibrated: the same field in every cell.
  o.bias = mfm::map::BiasMode::kZero;
  const auto m0 = mfm::map::build_map({{"walk", s.rec}}, o);
  ASSERT_EQ(m0.valid_cell_count(), m.valid_cell_count());
  double worst = 0;
  for (int iy = 0; iy < m.geometry().ny; ++iy)
    for (int ix = 0; ix < m.geometry().nx; ++ix)
      if (m.valid(ix, iy)) worst = std::max(worst, (m.field_n_uT(ix, iy) - m0.field_n_uT(ix, iy)).norm());
  EXPECT_LT(worst, 1e-6);
  // Without the calibration the copies' offsets blur the map.
  o.bias = mfm::map::BiasMode::kZero;
  const auto blurred = mfm::map::build_map(recs, o);
  double off = 0;
  for (int iy = 0; iy < m.geometry().ny; ++iy)
    for (int ix = 0; ix < m.geometry().nx; ++ix)
      if (m.valid(ix, iy) && blurred.valid(ix, iy)) off = std::max(off, blurred.spread_uT(ix, iy).value_or(0) - m.spread_uT(ix, iy).value_or(0));
  EXPECT_GT(off, 1.0);
  // One recording has nothing to overlap with.
  o.bias = mfm::map::BiasMode::kOverlap;
  EXPECT_THROW((void)mfm::map::build_map({recs[0]}, o), std::invalid_argument);
}

TEST(BuildMap, ErrorsNameTheRecording) {
  const SimulatedWalk s = simulate(2, phone_profile("pixel2"));
  mfm::map::BuildMapOptions o;  // auto: a test walk has no foot IMU, landmarks or reference poses
  try {
    (void)mfm::map::build_map({{"walkA", s.rec}}, o);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("walkA: no survey pose source"), std::string::npos) << e.what();
  }
  o.poses.source = mfm::map::PoseSource::kReference;
  try {
    (void)mfm::map::build_map({{"walkA", s.rec}}, o);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("walkA: no reference poses"), std::string::npos) << e.what();
  }
  o.poses.source = mfm::map::PoseSource::kTruth;  // no reference field: not observable
  try {
    (void)mfm::map::build_map({{"walkB", s.rec}}, o);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("walkB"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("NOT OBSERVABLE"), std::string::npos) << e.what();
  }
  o.require_observable_bias = false;  // asked for: the weak-mode bias is used as it is
  EXPECT_NO_THROW((void)mfm::map::build_map({{"walkB", s.rec}}, o));
  EXPECT_THROW((void)mfm::map::build_map({}, o), std::invalid_argument);
  // Recordings in different local frames cannot be pooled.
  mfm::io::Recording other = s.rec;
  other.meta.origin = mfm::io::GeodeticOrigin{1, 2, 3};
  mfm::io::Recording first = s.rec;
  first.meta.origin.reset();
  o.bias = mfm::map::BiasMode::kZero;
  EXPECT_THROW((void)mfm::map::build_map({{"a", first}, {"b", other}}, o), std::runtime_error);
}

TEST(SurveyPoses, SourcesByName) {
  for (const auto& n : mfm::map::pose_source_names())
    EXPECT_EQ(mfm::map::pose_source_name(mfm::map::parse_pose_source(n)), n);
  EXPECT_THROW(mfm::map::parse_pose_source("teleport"), std::invalid_argument);
  mfm::io::Recording rec;
  rec.reference_poses.resize(3);
  mfm::map::SurveyPoseOptions o;
  EXPECT_EQ(mfm::map::survey_poses(rec, o, "r").size(), 3u);
  o.source = mfm::map::PoseSource::kTruth;
  EXPECT_THROW(mfm::map::survey_poses(rec, o, "r"), std::runtime_error);
}

}  // namespace
