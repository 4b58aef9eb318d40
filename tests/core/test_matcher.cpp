// Magnetic matching core (include/mfm/matcher.hpp, Eqs. 18-29), first part, on the synthetic
// world of core/matcher_test_world.hpp: recovery of a known offset to a fraction of a cell despite
// a body-frame bias, the differential profile is what defeats the bias, the scale refinement, the
// search grid follows the PDR covariance, Eq. 18's rotation sense, candidates leaving the map, a
// flat field gives no confident fix, short and invalid input; for float and double. The
// Jacobians and the search itself: test_matcher_search.cpp.
//
// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include "core/matcher_test_world.hpp"

namespace {

template <class T>
class Matching : public ::testing::Test {};
TYPED_TEST_SUITE(Matching, Scalars);

TYPED_TEST(Matching, RecoversAKnownOffsetDespiteABodyFrameBias) {
  using T = TypeParam;
  const TestMap<T> map;
  const Walk w;
  double err = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_EQ(r.candidate_count, 21 * 21 * 25);  // 3 m and 12 deg half-widths
  EXPECT_EQ(r.candidates_skipped, 0);
  // The grid candidate is within one step, the refinement within a fraction of a cell.
  EXPECT_LT(err, 0.1) << "xi " << r.xi.transpose();
  // The free scale costs a little of the rotation's accuracy (0.3 deg without it).
  EXPECT_NEAR(double(r.xi[2]), w.dtheta, 0.5 * kDeg);
  EXPECT_NEAR(double(r.xi[mfm::match::kDs]), 0.0, 0.01);  // no step-length error in this walk
  EXPECT_NEAR(double(r.xi_grid[2]), w.dtheta, 1.0 * kDeg);
  EXPECT_GT(r.gn_iterations, 0);
  EXPECT_LT(r.sigma0_raw_uT, r.rms_before_uT);  // the refinement lowered the residual
  EXPECT_LT(double(r.sigma0_raw_uT), 1.5);      // noise 0.3 uT per sample, averaged, differenced
  EXPECT_EQ(r.sigma0_uT, T(1));                 // floored at the magnetometer noise
  // A confident, finite fix: sub-metre position noise, positive definite.
  EXPECT_TRUE(r.P_xi.allFinite());
  EXPECT_GT(r.R_xy_m2.determinant(), T(0));
  EXPECT_LT(double(r.R_xy_m2.trace()), 0.1);
  EXPECT_LT(double(r.R_last_xy_m2.trace()), 0.2);
  EXPECT_LE(r.best_score, r.second_score);
  EXPECT_GT(double(r.information_eigenvalues[0]), 1.0);
  // The first point and the fix's time.
  EXPECT_LT(r.t_last_s, T(14.5 / 1.2 + 0.1));
  EXPECT_GT(r.t_last_s, T(14.0 / 1.2));
}

TYPED_TEST(Matching, MeanRemovedDifferentialAlsoCancelsTheBias) {
  using T = TypeParam;
  const TestMap<T> map;
  const Walk w;
  mfm::MatchParams<T> params;
  params.differential = mfm::MagDifferentialMode::MeanRemoved;
  double err = 0;
  const auto r = match_walk(map, w, params, &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_LT(err, 0.1) << "xi " << r.xi.transpose();
}

// A PDR profile 10 % too long (a step-length error): the refinement's scale absorbs it and puts
// the current point right; without it the rigid fit leaves the end off by a good part of a metre.
TYPED_TEST(Matching, ScaleRefinementAbsorbsAStepLengthError) {
  using T = TypeParam;
  const TestMap<T> map;
  Walk w;
  w.pdr_scale = 1.1;
  double err_scaled = 0, err_rigid = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err_scaled);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_LT(err_scaled, 0.15) << "xi " << r.xi.transpose();
  EXPECT_NEAR(double(r.xi[mfm::match::kDs]), 1 / 1.1 - 1, 0.01);
  EXPECT_GT(double(r.P_xi(mfm::match::kDs, mfm::match::kDs)), 0.0);
  mfm::MatchParams<T> rigid;
  rigid.refine_scale = false;
  const auto r3 = match_walk(map, w, rigid, &err_rigid);
  ASSERT_EQ(r3.status, MatchStatus::Ok);
  EXPECT_EQ(r3.xi[mfm::match::kDs], T(0));
  EXPECT_EQ(r3.P_xi(mfm::match::kDs, mfm::match::kDs), T(0));
  EXPECT_GT(err_rigid, 3 * err_scaled);
  EXPECT_GT(err_rigid, 0.3);
}

// The raw body-frame field (no differential) matches without a bias but fails with one: the
// differential profile is what makes the match immune to the magnetometer's bias.
TYPED_TEST(Matching, WithoutTheDifferentialTheBiasDefeatsTheMatch) {
  using T = TypeParam;
  const TestMap<T> map;
  mfm::MatchParams<T> raw;
  raw.differential = mfm::MagDifferentialMode::None;
  Walk unbiased;
  unbiased.bias_b.setZero();
  double err_unbiased = 0, err_biased = 0, err_diff = 0;
  match_walk(map, unbiased, raw, &err_unbiased);
  EXPECT_LT(err_unbiased, 0.1);
  const Walk biased;
  const auto r_raw = match_walk(map, biased, raw, &err_biased);
  match_walk(map, biased, mfm::MatchParams<T>(), &err_diff);
  EXPECT_GT(err_biased, 0.6) << "raw match with a 44 uT bias should have been thrown off";
  EXPECT_LT(err_diff, 0.1);
  // The raw scores are dominated by the bias: |b|^2 ~ 2000 uT^2 per point.
  EXPECT_GT(double(r_raw.best_score), 100.0);
}

TYPED_TEST(Matching, SearchGridFollowsThePdrCovarianceAndHeadingSigma) {
  using T = TypeParam;
  const TestMap<T> map;
  Buffer<T> buf;
  Walk().feed(buf);
  auto m = std::make_unique<Matcher<T>>();
  const mfm::MatchParams<T> p;
  Eigen::Matrix<T, 2, 2> P;
  P << T(4), T(0.5), T(0.5), T(1);  // lambda_max = 2.5 + sqrt(2.25 + 0.25) = 4.081
  ASSERT_EQ(m->prepare(map.view(), buf, P, T(1 * kDeg), p), MatchStatus::Ok);
  EXPECT_NEAR(double(m->translation_halfwidth_m()), 3 * std::sqrt(2.5 + std::sqrt(2.5)), 1e-4);
  EXPECT_EQ(m->translation_steps(), 2 * 20 + 1);     // floor(6.06 / 0.3) = 20
  EXPECT_NEAR(double(m->rotation_halfwidth_rad()), 3 * kDeg, 1e-6);
  EXPECT_EQ(m->rotation_steps(), 7);
  EXPECT_EQ(m->candidate_count(), 41 * 41 * 7);
  // Clamped at both ends; non-finite inputs give the widest search.
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(0.01), T(0), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 7);  // 1 m
  EXPECT_EQ(m->rotation_steps(), 5);     // 2 deg
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(100), T(1), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 67);  // 10 m
  EXPECT_EQ(m->rotation_steps(), 81);     // 40 deg
  Eigen::Matrix<T, 2, 2> P_nan = pdr_cov<T>(1);
  P_nan(0, 0) = std::numeric_limits<T>::quiet_NaN();
  ASSERT_EQ(m->prepare(map.view(), buf, P_nan, std::numeric_limits<T>::quiet_NaN(), p), MatchStatus::Ok);
  EXPECT_EQ(m->translation_steps(), 67);
  EXPECT_EQ(m->rotation_steps(), 81);
  // Candidate order: ix fastest, then iy, then itheta; the centre is the zero offset.
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), p), MatchStatus::Ok);
  const int nt = m->translation_steps();
  const int centre = (m->rotation_steps() / 2 * nt + nt / 2) * nt + nt / 2;
  EXPECT_LT(m->candidate_xi(centre).norm(), T(1e-6));
  const auto xi1 = m->candidate_xi(centre + 1), xi_y = m->candidate_xi(centre + nt), xi_t = m->candidate_xi(centre + nt * nt);
  EXPECT_NEAR(double(xi1[0]), 0.3, 1e-6);
  EXPECT_NEAR(double(xi_y[1]), 0.3, 1e-6);
  EXPECT_NEAR(double(xi_t[2]), kDeg, 1e-7);
  EXPECT_NEAR(double(m->candidate_xi(0)[0]), -3.0, 1e-5);
  EXPECT_NEAR(double(m->candidate_xi(m->candidate_count() - 1)[2]), 12 * kDeg, 1e-6);
}

TYPED_TEST(Matching, ABestCandidateOnTheWindowsBorderIsFlagged) {
  using T = TypeParam;
  const TestMap<T> map;
  const Walk w;  // the truth is 1.05 m east, 0.75 m south of the PDR
  // The 3 m window holds the truth: an interior minimum.
  const auto inside = match_walk(map, w, mfm::MatchParams<T>());
  ASSERT_EQ(inside.status, MatchStatus::Ok);
  EXPECT_FALSE(inside.at_translation_edge);
  // The 1 m window (+-0.9 m in steps) does not: its best is on the eastern border, a bound.
  const auto bound = match_walk(map, w, mfm::MatchParams<T>(), nullptr, 0.01);
  ASSERT_EQ(bound.status, MatchStatus::Ok);
  EXPECT_TRUE(bound.at_translation_edge);
  EXPECT_NEAR(double(bound.xi_grid[0]), 0.9, 1e-5);
  // Each border, and nothing inside; no border in a window of one translation.
  Buffer<T> buf;
  w.feed(buf);
  auto m = std::make_unique<Matcher<T>>();
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(0.01), T(4 * kDeg), mfm::MatchParams<T>()), MatchStatus::Ok);
  const int nt = m->translation_steps();  // 7
  int edges = 0;
  for (int i = 0; i < m->candidate_count(); ++i) {
    const auto xi = m->candidate_xi(i);
    const bool border = std::max(std::abs(double(xi[0])), std::abs(double(xi[1]))) > 0.9 - 1e-5;
    EXPECT_EQ(m->on_translation_edge(i), border) << i;
    edges += border ? 1 : 0;
  }
  EXPECT_EQ(edges, (nt * nt - (nt - 2) * (nt - 2)) * m->rotation_steps());
  EXPECT_FALSE(m->on_translation_edge(-1));
  EXPECT_FALSE(m->on_translation_edge(m->candidate_count()));
  mfm::MatchParams<T> one;
  one.min_halfwidth_m = one.max_halfwidth_m = T(0.2);  // below one step: nt = 0
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), one), MatchStatus::Ok);
  ASSERT_EQ(m->translation_steps(), 1);
  for (int i = 0; i < m->candidate_count(); ++i) EXPECT_FALSE(m->on_translation_edge(i));
}

TYPED_TEST(Matching, Eq18RotatesCounterClockwiseAboutTheFirstPoint) {
  using T = TypeParam;
  const TestMap<T> map;
  // A straight profile walking east from (10, 10).
  std::vector<mfm::MagProfilePoint<T>> pts(20);
  for (int j = 0; j < 20; ++j) {
    pts[static_cast<std::size_t>(j)].p_xy_m = mfm::Vec2<T>(T(10 + 0.3 * j), T(10));
    pts[static_cast<std::size_t>(j)].m_b_uT = mfm::Vec3<T>(T(j), T(0), T(0));
  }
  auto m = std::make_unique<Matcher<T>>();
  ASSERT_EQ(m->prepare(map.view(), pts.data(), 20, pdr_cov<T>(1), T(0.05), mfm::MatchParams<T>()), MatchStatus::Ok);
  const Xi<T> xi = xi_of<T>(0.5, -0.25, 0.5 * kPiD);
  const mfm::Vec2<T> r = m->candidate_position_xy_m(xi, 10);  // 3 m east of the first point
  EXPECT_NEAR(double(r.x()), 10 + 0.5, 1e-5);                 // turned to 3 m north of it
  EXPECT_NEAR(double(r.y()), 10 + 3 - 0.25, 1e-5);
  const mfm::Vec2<T> r0 = m->candidate_position_xy_m(xi, 0);
  EXPECT_NEAR(double(r0.x()), 10.5, 1e-5);
  EXPECT_NEAR(double(r0.y()), 9.75, 1e-5);
  // Eq. 19/21: the reference is the map field seen from the rotated body frame.
  mfm::Vec3<T> m_ref = mfm::Vec3<T>::Zero(), B = mfm::Vec3<T>::Zero();  // GCC 12 -O3: -Wmaybe-uninitialized
  ASSERT_EQ(m->reference_field_b(xi, 10, &m_ref), mfm::MapLookupStatus::Ok);
  ASSERT_EQ(map.view().lookup(r, &B), mfm::MapLookupStatus::Ok);
  EXPECT_LT((m_ref - mfm::rotation_about_up<T>(xi[2]).transpose() * B).norm(), T(1e-4));
  // Any point carried with the profile moves as its profile points do.
  EXPECT_LT((m->transformed_position_xy_m(xi, pts[10].p_xy_m) - r).norm(), T(1e-5));
  // The scale stretches the profile about its first point: 3 m becomes 4.5 m.
  const mfm::Vec2<T> r_s = m->candidate_position_xy_m(xi_of<T>(0.5, -0.25, 0.5 * kPiD, 0.5), 10);
  EXPECT_NEAR(double(r_s.x()), 10 + 0.5, 1e-5);
  EXPECT_NEAR(double(r_s.y()), 10 + 4.5 - 0.25, 1e-5);
}

TYPED_TEST(Matching, CandidatesLeavingTheMapAreSkipped) {
  using T = TypeParam;
  const TestMap<T> map;
  Walk w;
  w.start = Vec2d(1.6, 9.0);  // the walk starts 1.6 m from the map's west edge
  double err = 0;
  const auto r = match_walk(map, w, mfm::MatchParams<T>(), &err);
  ASSERT_EQ(r.status, MatchStatus::Ok);
  EXPECT_GT(r.candidates_skipped, 0);
  EXPECT_LT(r.candidates_skipped, r.candidate_count);
  EXPECT_EQ(r.candidates_evaluated + r.candidates_skipped, r.candidate_count);
  EXPECT_LT(err, 0.1);

  // Allowing 20 % of the points off the map scores some of the skipped candidates.
  mfm::MatchParams<T> lenient;
  lenient.min_valid_fraction = T(0.8);
  const auto r2 = match_walk(map, w, lenient, &err);
  EXPECT_LT(r2.candidates_skipped, r.candidates_skipped);
  EXPECT_LT(err, 0.1);

  // A profile entirely off the map: nothing to score.
  Buffer<T> buf;
  Walk far;
  far.start = Vec2d(60, 60);
  far.feed(buf);
  auto m = std::make_unique<Matcher<T>>();
  auto ws = std::make_unique<Workspace<T>>();
  ASSERT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>()), MatchStatus::Ok);
  const auto none = m->match(*ws);
  EXPECT_EQ(none.status, MatchStatus::NoValidCandidate);
  EXPECT_EQ(none.candidates_skipped, m->candidate_count());
  EXPECT_EQ(none.candidates_evaluated, 0);
  EXPECT_EQ(none.best_index, -1);
}

TYPED_TEST(Matching, FlatFieldGivesNoConfidentFix) {
  using T = TypeParam;
  const TestMap<T> flat(true);
  const Walk w;
  const auto r = match_walk(flat, w, mfm::MatchParams<T>());
  EXPECT_EQ(r.status, MatchStatus::NotObservable);
  EXPECT_TRUE(r.P_xi.allFinite());
  EXPECT_TRUE(r.R_xy_m2.allFinite());
  EXPECT_TRUE(r.R_last_xy_m2.allFinite());
  EXPECT_TRUE(r.p_last_xy_m.allFinite());
  // Both position directions get the unobservable variance (100 m sigma), never a small one.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<T, 2, 2>> es(r.R_xy_m2);
  EXPECT_GE(double(es.eigenvalues()[0]), 1e4 * 0.99);
  EXPECT_EQ(r.information_eigenvalues[0], T(0));
  EXPECT_GE(r.sigma0_uT, T(1));
}

TYPED_TEST(Matching, ProfileTooShortAndInvalidInput) {
  using T = TypeParam;
  const TestMap<T> map;
  std::vector<mfm::MagProfilePoint<T>> pts(12);
  for (int j = 0; j < 12; ++j) pts[static_cast<std::size_t>(j)].p_xy_m = mfm::Vec2<T>(T(10 + 0.3 * j), T(10));
  auto m = std::make_unique<Matcher<T>>();
  auto ws = std::make_unique<Workspace<T>>();
  const mfm::MatchParams<T> p;  // min_points 10
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 9, pdr_cov<T>(1), T(0.05), p), MatchStatus::ProfileTooShort);
  EXPECT_EQ(m->candidate_count(), 0);
  EXPECT_EQ(m->match(*ws).status, MatchStatus::ProfileTooShort);
  EXPECT_EQ(m->score_candidate(0, *ws).status, mfm::CandidateStatus::BadIndex);
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), p), MatchStatus::Ok);
  EXPECT_EQ(m->score_candidate(-1, *ws).status, mfm::CandidateStatus::BadIndex);
  EXPECT_EQ(m->score_candidate(m->candidate_count(), *ws).status, mfm::CandidateStatus::BadIndex);
  pts[3].m_b_uT.x() = std::numeric_limits<T>::quiet_NaN();
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), p), MatchStatus::InvalidInput);
  mfm::MatchParams<T> bad;
  bad.translation_step_m = T(0);
  EXPECT_FALSE(bad.is_valid());
  pts[3].m_b_uT.x() = T(0);
  EXPECT_EQ(m->prepare(map.view(), pts.data(), 12, pdr_cov<T>(1), T(0.05), bad), MatchStatus::InvalidInput);
}

}  // namespace
