// Magnetic matching core (include/mfm/matcher.hpp), second part: the Jacobians of Eqs. 26 and 29
// and of the body-frame reference (attitude term included) against central differences, the
// refinement's gradient, the search against the exhaustive minimum, its invariance to the split
// of the candidate range (the threads'), and the allocation-free path; for float and double. The
// synthetic world: core/matcher_test_world.hpp.
//
// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include "core/matcher_test_world.hpp"

#include <cmath>
#include <limits>

namespace {

template <class T>
class MatchingSearch : public ::testing::Test {};
TYPED_TEST_SUITE(MatchingSearch, Scalars);

/// A prepared matcher on the standard walk, with xi near the truth for the Jacobian tests.
template <class T>
struct Prepared {
  TestMap<T> map;
  Walk w;
  Buffer<T> buf;
  std::unique_ptr<Matcher<T>> m = std::make_unique<Matcher<T>>();
  std::unique_ptr<Workspace<T>> ws = std::make_unique<Workspace<T>>();
  Prepared() {
    w.feed(buf);
    EXPECT_EQ(m->prepare(map.view(), buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>()), MatchStatus::Ok);
  }
  /// Whether r lies at least `margin` (fraction of a cell) from every cell-centre line.
  bool away_from_kinks(const mfm::Vec2<T>& r, double margin) const {
    const auto frac = [](double u) { return u - std::floor(u); };
    const double fx = frac(double(r.x()) / 0.3), fy = frac(double(r.y()) / 0.3);
    return fx > margin && fx < 1 - margin && fy > margin && fy < 1 - margin;
  }
};

TYPED_TEST(MatchingSearch, JacobiansMatchCentralDifferences) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  // Margin from the cell-centre lines, as a fraction of a cell: the difference step times the
  // largest lever arm (14 m) plus the step itself, with room to spare.
  const double margin = std::is_same<T, float>::value ? 0.3 : 0.05;
  int checked = 0;
  for (const Xi<T>& xi : {xi_of<T>(0.9, -0.6, 5 * kDeg, 0.04), xi_of<T>(1.07, -0.52, -3 * kDeg, -0.07),
                          xi_of<T>(-0.4, 0.13, 8 * kDeg, 0.0), xi_of<T>(0.2, 0.2, 0, 0.1)}) {
  for (int j = 0; j < m.point_count(); ++j) {
    // Eq. 29 is smooth everywhere.
    Eigen::Matrix<T, 2, 4> A;
    const mfm::Vec2<T> r = m.candidate_position_xy_m(xi, j, &A);
    const auto pos = [&](const Xi<T>& x) -> mfm::Vec2<T> { return m.candidate_position_xy_m(x, j); };
    EXPECT_TRUE(mfm::test::jacobian_matches(A, pos, xi)) << j;
    // The interpolant has kinks on the cell-centre lines: probe only points well inside a cell.
    if (!s.away_from_kinks(r, margin)) continue;
    ++checked;
    mfm::Vec3<T> m_ref;
    Eigen::Matrix<T, 3, 4> J;
    ASSERT_EQ(m.reference_field_b(xi, j, &m_ref, &J), mfm::MapLookupStatus::Ok);
    const auto ref = [&](const Xi<T>& x) -> mfm::Vec3<T> {
      mfm::Vec3<T> v = mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
      m.reference_field_b(x, j, &v);
      return v;
    };
    EXPECT_TRUE(mfm::test::jacobian_matches(J, ref, xi)) << j;
    // Without the attitude term (the paper's Jacobian) the dtheta column is wrong.
    Eigen::Matrix<T, 3, 4> H;
    ASSERT_EQ(m.eq26_block(xi, j, &H), mfm::MapLookupStatus::Ok);
    const auto B_n = [&](const Xi<T>& x) -> mfm::Vec3<T> {
      mfm::Vec3<T> v = mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
      Eigen::Matrix<T, 3, 2> G;  // unused; with it GCC 12 sees every corner of the lookup filled
      s.map.view().lookup(m.candidate_position_xy_m(x, j), &v, &G);
      return v;
    };
    EXPECT_TRUE(mfm::test::jacobian_matches(H, B_n, xi)) << j;  // Eq. 26
    using Mat34 = Eigen::Matrix<T, 3, 4>;
    const Mat34 without_attitude =
        m.reference_field_b(xi, j, &m_ref) == mfm::MapLookupStatus::Ok
            ? Mat34(s.buf.point(j).C_b_n.transpose() * mfm::rotation_about_up<T>(xi[2]).transpose() * H)
            : Mat34(Mat34::Zero());
    EXPECT_LT((without_attitude.template leftCols<2>() - J.template leftCols<2>()).norm(), T(1e-3) * (T(1) + J.norm()));
    EXPECT_LT((without_attitude.col(3) - J.col(3)).norm(), T(1e-3) * (T(1) + J.norm()));  // the scale: no attitude term
    EXPECT_GT((without_attitude.col(2) - J.col(2)).norm(), T(1));  // |B| ~ 50 uT per rad
  }
  }
  EXPECT_GE(checked, 10);
}

// The Gauss-Newton objective's gradient -2 g matches central differences of its cost (double
// only: with float's step the points cross the interpolant's kinks).
TYPED_TEST(MatchingSearch, RefinementGradientMatchesTheCost) {
  using T = TypeParam;
  if constexpr (std::is_same<T, double>::value) {
    const Prepared<T> s;
    const auto& m = *s.m;
    std::vector<int> points(static_cast<std::size_t>(m.point_count()));
    for (int j = 0; j < m.point_count(); ++j) points[static_cast<std::size_t>(j)] = j;
    const Xi<T> xi = xi_of<T>(0.9, -0.6, 5 * kDeg, 0.03);
    T cost = 0;
    Eigen::Matrix<T, 4, 4> JtJ;
    Xi<T> g;
    int n = 0;
    ASSERT_TRUE(m.gn_evaluate(xi, points.data(), m.point_count(), *s.ws, &cost, &JtJ, &g, &n));
    EXPECT_EQ(n, m.point_count() - 1);
    const auto f = [&](const Xi<T>& x) -> Eigen::Matrix<T, 1, 1> {
      T c = 0;
      Eigen::Matrix<T, 4, 4> A;
      Xi<T> b;
      int k = 0;
      EXPECT_TRUE(m.gn_evaluate(x, points.data(), m.point_count(), *s.ws, &c, &A, &b, &k));
      return Eigen::Matrix<T, 1, 1>(c);
    };
    const Eigen::Matrix<T, 1, 4> grad = -2 * g.transpose();
    EXPECT_TRUE(mfm::test::jacobian_matches(grad, f, xi, 1e-4, 1e-6));
  }
}

TYPED_TEST(MatchingSearch, SearchEqualsTheExhaustiveMinimum) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  // Brute force without abandoning.
  int best = -1, evaluated = 0, skipped = 0;
  T best_score = std::numeric_limits<T>::infinity(), second = best_score;
  for (int i = 0; i < m.candidate_count(); ++i) {
    const auto c = m.score_candidate(i, *s.ws);
    ASSERT_NE(c.status, mfm::CandidateStatus::Abandoned);
    if (c.status == mfm::CandidateStatus::LeftMap) {
      ++skipped;
      continue;
    }
    ++evaluated;
    if (c.score < best_score) {
      second = best_score;
      best_score = c.score;
      best = i;
    } else if (c.score < second) {
      second = c.score;
    }
  }
  const auto r = m.search(*s.ws);
  EXPECT_EQ(r.best_index, best);
  EXPECT_EQ(r.best_score, best_score);
  EXPECT_EQ(r.second_score, second);
  EXPECT_EQ(r.evaluated, evaluated);
  EXPECT_EQ(r.skipped, skipped);
  EXPECT_GT(r.abandoned, r.evaluated / 2);  // early abandon does prune most of the grid
}

TYPED_TEST(MatchingSearch, ResultIsIdenticalForAnySplitOfTheCandidateRange) {
  using T = TypeParam;
  const Prepared<T> s;
  const auto& m = *s.m;
  const auto whole = m.search(*s.ws);
  mfm::MatchParams<T> no_abandon = m.params();
  no_abandon.early_abandon = false;
  auto m2 = std::make_unique<Matcher<T>>();
  ASSERT_EQ(m2->prepare(s.map.view(), s.buf, pdr_cov<T>(1), T(4 * kDeg), no_abandon), MatchStatus::Ok);
  const auto exhaustive = m2->search(*s.ws);
  const auto same = [](const mfm::MatchSearchResult<T>& a, const mfm::MatchSearchResult<T>& b) {
    return a.best_index == b.best_index && a.best_score == b.best_score && a.second_score == b.second_score &&
           a.evaluated == b.evaluated && a.skipped == b.skipped;
  };
  EXPECT_TRUE(same(whole, exhaustive));
  EXPECT_EQ(exhaustive.abandoned, 0);

  std::mt19937 rng(17);
  const int n = m.candidate_count();
  for (int trial = 0; trial < 6; ++trial) {
    // Random cut points (empty pieces included), merged in a random order, folded left or pairwise.
    std::uniform_int_distribution<int> cut(0, n), pieces_d(1, 9);
    std::vector<int> cuts = {0, n};
    const int n_pieces = pieces_d(rng);
    for (int i = 1; i < n_pieces; ++i) cuts.push_back(cut(rng));
    if (trial == 0) cuts.push_back(whole.best_index);   // a piece starting at the best
    if (trial == 1) cuts.push_back(whole.best_index + 1);  // a piece ending at the best
    std::sort(cuts.begin(), cuts.end());
    std::vector<mfm::MatchSearchResult<T>> parts;
    for (std::size_t i = 0; i + 1 < cuts.size(); ++i) parts.push_back(m.search(cuts[i], cuts[i + 1], *s.ws));
    std::shuffle(parts.begin(), parts.end(), rng);
    mfm::MatchSearchResult<T> left;
    for (const auto& p : parts) left = mfm::merge_search_results(left, p);
    EXPECT_TRUE(same(left, whole)) << "trial " << trial << " left fold";
    while (parts.size() > 1) {
      std::vector<mfm::MatchSearchResult<T>> next;
      for (std::size_t i = 0; i + 1 < parts.size(); i += 2) next.push_back(mfm::merge_search_results(parts[i + 1], parts[i]));
      if (parts.size() % 2 == 1) next.push_back(parts.back());
      parts.swap(next);
    }
    EXPECT_TRUE(same(parts[0], whole)) << "trial " << trial << " pairwise";
    // The pieces sharing one abandon threshold (as on several threads), searched in a random
    // order: the same result, with at least as much abandoned as the pieces alone.
    {
      std::vector<std::size_t> order(cuts.size() - 1);
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::shuffle(order.begin(), order.end(), rng);
      mfm::SharedAbandonThreshold shared;
      mfm::MatchSearchResult<T> merged, alone;
      for (const std::size_t i : order) {
        merged = mfm::merge_search_results(merged, m.search(cuts[i], cuts[i + 1], *s.ws, &shared));
        alone = mfm::merge_search_results(alone, m.search(cuts[i], cuts[i + 1], *s.ws));
      }
      EXPECT_TRUE(same(merged, whole)) << "trial " << trial << " shared threshold";
      EXPECT_GE(merged.abandoned, alone.abandoned) << "trial " << trial;
      EXPECT_LE(double(whole.second_score), double(shared.load<T>())) << "the shared bound is above the second-best";
    }
    // And the refined result from the merged search is the same fix.
    const auto a = m.finish(parts[0], *s.ws), b = m.finish(whole, *s.ws);
    EXPECT_EQ(a.xi, b.xi);
    EXPECT_EQ(a.P_xi, b.P_xi);
  }
  // Merging with an empty result changes nothing, in either order.
  EXPECT_TRUE(same(mfm::merge_search_results(whole, mfm::MatchSearchResult<T>()), whole));
  EXPECT_TRUE(same(mfm::merge_search_results(mfm::MatchSearchResult<T>(), whole), whole));
  // Ties go to the lower index whatever the order.
  mfm::MatchSearchResult<T> a, b;
  mfm::add_scored_candidate(a, 7, T(2));
  mfm::add_scored_candidate(b, 3, T(2));
  mfm::add_scored_candidate(b, 9, T(5));
  EXPECT_EQ(mfm::merge_search_results(a, b).best_index, 3);
  EXPECT_EQ(mfm::merge_search_results(b, a).best_index, 3);
  EXPECT_EQ(mfm::merge_search_results(a, b).second_score, T(2));
}

// The prefilter (matcher.hpp) only skips what score_candidate() would skip: with it and without
// it the search gives the same best and second-best candidate and scores, bit for bit, and the
// same evaluated and skipped counts; and the cell-aligned scores are those of a lookup per point
// to rounding. On a map with scattered invalid cells and a hole, a wide
// window (+-6 m) that runs off the map, steps of one and two cells (and a step that is not a whole number
// of cells, where it stays off), min_valid_fraction 1 and 0.5, and a profile whose points lie
// exactly on cell-centre lines (the uncertain case).
TYPED_TEST(MatchingSearch, CellAlignedScoringAndPrefilterGiveTheLookupsResult) {
  using T = TypeParam;
  TestMap<T> map;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u01(0, 1);
  for (int iy = 0; iy < map.g.ny; ++iy)
    for (int ix = 0; ix < map.g.nx; ++ix) {
      const bool hole = ix >= 40 && ix < 55 && iy >= 25 && iy < 35;
      if (hole || u01(rng) < 0.04) map.valid[static_cast<std::size_t>(map.g.linear_index(ix, iy))] = 0;
    }
  Walk w;
  w.start = Vec2d(3.0, 4.0);  // near the south-west corner: a 10 m window leaves the map
  Buffer<T> buf;
  w.feed(buf);
  std::vector<mfm::MagProfilePoint<T>> on_lines;
  for (int j = 0; j < buf.point_count(); ++j) {
    mfm::MagProfilePoint<T> p = buf.point(j);
    p.p_xy_m = (p.p_xy_m / T(0.3)).array().round().matrix() * T(0.3);  // onto the cell centres
    on_lines.push_back(p);
  }
  const auto same = [](const mfm::MatchSearchResult<T>& a, const mfm::MatchSearchResult<T>& b) {
    return a.best_index == b.best_index && a.best_score == b.best_score && a.second_score == b.second_score &&
           a.evaluated == b.evaluated && a.skipped == b.skipped;
  };
  auto ws = std::make_unique<Workspace<T>>();
  int active = 0, full_batches = 0;
  for (const double step : {0.3, 0.6, 0.45}) {
    for (const double min_valid : {1.0, 0.5}) {
      for (const bool lines : {false, true}) {
        mfm::MatchParams<T> p;
        p.translation_step_m = T(step);
        p.min_valid_fraction = T(min_valid);
        p.rotation_step_rad = T(3 * kDeg);
        auto with = std::make_unique<Matcher<T>>(), without = std::make_unique<Matcher<T>>();
        const auto prep = [&](Matcher<T>& m, bool prefilter) {
          p.prefilter = prefilter;
          return lines ? m.prepare(map.view(), on_lines.data(), static_cast<int>(on_lines.size()), pdr_cov<T>(2),
                                   T(3 * kDeg), p)
                       : m.prepare(map.view(), buf, pdr_cov<T>(2), T(3 * kDeg), p);
        };
        ASSERT_EQ(prep(*with, true), MatchStatus::Ok);
        ASSERT_EQ(prep(*without, false), MatchStatus::Ok);
        const std::string what = "step " + std::to_string(step) + " min_valid " + std::to_string(min_valid) +
                                 (lines ? " on the centre lines" : "");
        EXPECT_EQ(with->prefilter_active(), step != 0.45) << what;
        EXPECT_FALSE(without->prefilter_active());
        const auto a = with->search(*ws), b = without->search(*ws);
        EXPECT_TRUE(same(a, b)) << what << ": best " << a.best_index << " / " << b.best_index << ", skipped "
                                << a.skipped << " / " << b.skipped;
        // The DTW's abandon test of kMatchLanes candidates at once (the default), against one at a time.
        p.batched_dtw = false;
        auto single = std::make_unique<Matcher<T>>();
        ASSERT_EQ(prep(*single, true), MatchStatus::Ok);
        p.batched_dtw = true;
        const auto one_by_one = single->search(*ws);
        EXPECT_TRUE(same(a, one_by_one)) << what << ": best " << a.best_index << " / " << one_by_one.best_index;
        full_batches += with->cell_aligned() ? one_by_one.evaluated / mfm::kMatchLanes : 0;
        // The prefilter a word of translations at a time, from the map's corner planes.
        auto planes = std::make_unique<Matcher<T>>();
        const auto bits_view = map.view_with_corner_bits();
        ASSERT_EQ(lines ? planes->prepare(bits_view, on_lines.data(), static_cast<int>(on_lines.size()), pdr_cov<T>(2),
                                          T(3 * kDeg), p)
                        : planes->prepare(bits_view, buf, pdr_cov<T>(2), T(3 * kDeg), p),
                  MatchStatus::Ok);
        const auto by_words = planes->search(*ws);
        EXPECT_TRUE(same(a, by_words)) << what << ": best " << a.best_index << " / " << by_words.best_index
                                       << ", skipped " << a.skipped << " / " << by_words.skipped;
        EXPECT_GT(b.skipped, with->candidate_count() / 10) << what;  // the window leaves the map
        EXPECT_GT(b.evaluated, 0) << what;
        active += with->prefilter_active();
        // Cell-aligned scoring is Eq. 20 at the same positions up to rounding: against a lookup per
        // point (cell_aligned off), the same best candidate and counts, scores equal to rounding.
        p.cell_aligned = false;
        auto reference = std::make_unique<Matcher<T>>();
        ASSERT_EQ(prep(*reference, true), MatchStatus::Ok);
        EXPECT_FALSE(reference->cell_aligned());
        EXPECT_EQ(with->cell_aligned(), step != 0.45) << what;
        const auto c = reference->search(*ws);
        const double tol = std::is_same<T, float>::value ? 1e-3 : 1e-9;
        EXPECT_EQ(c.best_index, b.best_index) << what;
        EXPECT_NEAR(double(c.best_score), double(b.best_score), tol * double(b.best_score)) << what;
        EXPECT_NEAR(double(c.second_score), double(b.second_score), tol * double(b.second_score)) << what;
        EXPECT_EQ(c.evaluated, b.evaluated) << what;
        EXPECT_EQ(c.skipped, b.skipped) << what;
        p.cell_aligned = true;
        // Any split of the range (a piece may start inside a row) gives the same again.
        const int n = with->candidate_count();
        auto left = with->search(0, n / 3 + 7, *ws);
        left = mfm::merge_search_results(left, with->search(n / 3 + 7, n, *ws));
        EXPECT_TRUE(same(left, b)) << what << " (split)";
      }
    }
  }
  EXPECT_EQ(active, 8);
  EXPECT_GT(full_batches, 20);  // candidates went through the lanes in full batches
}

TYPED_TEST(MatchingSearch, SearchScoreAndFinishDoNotAllocate) {
  using T = TypeParam;
  Prepared<T> s;
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  auto m = std::make_unique<Matcher<T>>();
  mfm::MatchResult<T> r;
  const int allocations = mfm_test::eigen_allocations_in([&] {
    m->prepare(s.map.view(), s.buf, pdr_cov<T>(1), T(4 * kDeg), mfm::MatchParams<T>());
    const auto part = m->search(0, m->candidate_count() / 3, *s.ws);
    const auto c = m->score_candidate(m->candidate_count() / 2, *s.ws);
    (void)c;
    r = m->finish(mfm::merge_search_results(part, m->search(m->candidate_count() / 3, m->candidate_count(), *s.ws)), *s.ws);
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(r.status, MatchStatus::Ok);
}

}  // namespace

// The shared threshold: starts at +inf, only ever lowers, rounds a double up to the next float
// (never below the score it was given), ignores NaN and negative scores.
TEST(SharedAbandonThreshold, LowersOnlyAndNeverBelowTheScore) {
  mfm::SharedAbandonThreshold t;
  EXPECT_EQ(t.load<double>(), std::numeric_limits<double>::infinity());
  t.lower_to(2.5);
  EXPECT_EQ(t.load<double>(), 2.5);
  t.lower_to(3.0);
  EXPECT_EQ(t.load<double>(), 2.5);
  const double third = 1.0 / 3.0;  // not a float
  t.lower_to(third);
  EXPECT_GE(t.load<double>(), third);
  EXPECT_LT(t.load<double>(), third + 1e-7);
  EXPECT_GE(double(t.load<float>()), third);
  t.lower_to(std::numeric_limits<double>::quiet_NaN());
  t.lower_to(-1.0);
  EXPECT_GE(t.load<double>(), third);
  t.lower_to(0.0f);
  EXPECT_EQ(t.load<float>(), 0.0f);
}
