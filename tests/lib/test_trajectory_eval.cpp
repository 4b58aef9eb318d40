// Trajectory errors on hand-made cases with known answers.
#include <gtest/gtest.h>

#include <fstream>

#include "mfm/eval/stats.hpp"
#include "mfm/eval/trajectory_eval.hpp"
#include "mfm/io/error.hpp"
#include "test_data.hpp"

namespace {

using mfm::io::Trajectory;

Trajectory line() {  // walks east at 1 m/s from (0, 0), t = 0..10 s, sampled at 1 Hz
  Trajectory t;
  for (int i = 0; i <= 10; ++i) {
    t.t_s.push_back(i);
    t.p_n_m.push_back({double(i), 0.0});
  }
  return t;
}

TEST(TrajectoryEval, InterpolatesLinearlyAndNotOutsideItsSpan) {
  Eigen::Vector2d p;
  ASSERT_TRUE(mfm::eval::position_at(line(), 2.25, &p));
  EXPECT_DOUBLE_EQ(p.x(), 2.25);
  ASSERT_TRUE(mfm::eval::position_at(line(), 10.0, &p));
  EXPECT_DOUBLE_EQ(p.x(), 10.0);
  EXPECT_FALSE(mfm::eval::position_at(line(), 10.5, &p));
  EXPECT_FALSE(mfm::eval::position_at(line(), -0.1, &p));
}

TEST(TrajectoryEval, ErrorsAgainstTruthWithAKnownOffset) {
  // Truth is 3 m north of the estimate at 4 Hz from t = 0.5 s: every error is 3 m.
  std::vector<mfm::io::PoseSample> truth;
  for (int i = 2; i <= 44; ++i) truth.push_back({0.25 * i, {0.25 * i, 3.0, 1.3}, Eigen::Quaterniond::Identity()});
  const auto e = mfm::eval::errors_vs_truth(line(), truth, 1.0);
  EXPECT_EQ(e.reference_points, 41u);    // t = 1.0 .. 11.0
  EXPECT_EQ(e.error_m.size(), 37u);      // t = 1.0 .. 10.0 inside the estimate
  const auto s = mfm::eval::error_stats(e.error_m);
  EXPECT_NEAR(s.rms, 3.0, 1e-12);
  EXPECT_NEAR(s.p95, 3.0, 1e-12);
}

TEST(TrajectoryEval, ErrorsAtLandmarks) {
  std::vector<mfm::io::Landmark> lm{{1.0, {1.0, 4.0}, 0}, {5.0, {8.0, 0.0}, 0}, {20.0, {0.0, 0.0}, 0}};
  const auto e = mfm::eval::errors_vs_landmarks(line(), lm);
  ASSERT_EQ(e.error_m.size(), 2u);
  EXPECT_DOUBLE_EQ(e.error_m[0], 4.0);
  EXPECT_DOUBLE_EQ(e.error_m[1], 3.0);
  EXPECT_EQ(e.reference_points, 3u);
}

TEST(TrajectoryEval, ReadsLocateOutputWithExtraColumns) {
  const auto dir = mfm::test::scratch_dir("traj_read");
  std::ofstream(dir / "t.csv") << "t_s,x_m,y_m,heading_deg,sigma_m,mode\n0,1,2,90,0.5,pdr\n1,2,2,90,0.6,matched\n";
  const auto t = mfm::io::read_track_csv(dir / "t.csv");
  ASSERT_EQ(t.t_s.size(), 2u);
  EXPECT_EQ(t.p_n_m[1], Eigen::Vector2d(2, 2));
  std::ofstream(dir / "bad.csv") << "t_s,x_m\n0,1\n";
  EXPECT_THROW(mfm::io::read_track_csv(dir / "bad.csv"), mfm::io::InputError);
}

}  // namespace
