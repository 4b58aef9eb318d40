// Dynamic time warping core (include/mfm/dtw.hpp): exact on identical and sample-duplicated
// sequences, small on a time-stretched copy where the sample-by-sample distance is not, equal to a
// brute-force minimum over every warping path, band limits (and the widening to |na - nb|), early
// abandon (identical when not abandoned, provably above the threshold when abandoned), exact
// symmetry, +inf for empty / too long / non-finite input, no allocation; for float and double.

// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "mfm/dtw.hpp"

namespace {

constexpr int kCap = 64;

template <class T>
class Dtw : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(Dtw, Scalars);

template <class T>
using Seq = std::vector<mfm::Vec3<T>>;

template <class T>
Seq<T> random_sequence(int n, std::mt19937& rng, double scale = 10.0) {
  std::normal_distribution<double> g(0.0, scale);
  Seq<T> s(static_cast<std::size_t>(n));
  for (auto& v : s) v = mfm::Vec3<T>(T(g(rng)), T(g(rng)), T(g(rng)));
  return s;
}

/// A smooth 3-D curve of a parameter u in [0, 1].
template <class T>
mfm::Vec3<T> curve(double u) {
  return mfm::Vec3<T>(T(10 * std::sin(6.0 * u)), T(8 * std::cos(9.0 * u + 0.3)), T(5 * std::sin(3.0 * u) * std::cos(5.0 * u)));
}

template <class T>
mfm::DtwResult<T> run(const Seq<T>& a, const Seq<T>& b, int band, T abandon = std::numeric_limits<T>::infinity()) {
  mfm::DtwWorkspace<T, kCap> ws;
  return mfm::dtw(a.data(), static_cast<int>(a.size()), b.data(), static_cast<int>(b.size()), band, ws, abandon);
}

/// Brute force over every warping path inside the effective band: minimum total cost (in double)
/// and the length of the path that attains it.
struct Brute {
  double total = std::numeric_limits<double>::infinity();
  int length = 0;
};
template <class T>
void brute_recurse(const Seq<T>& a, const Seq<T>& b, int w, int i, int j, double acc, int len, Brute* best) {
  const int na = static_cast<int>(a.size()), nb = static_cast<int>(b.size());
  if (std::abs(i - j) > w) return;
  acc += (a[static_cast<std::size_t>(i)] - b[static_cast<std::size_t>(j)]).template cast<double>().squaredNorm();
  ++len;
  if (i == na - 1 && j == nb - 1) {
    if (acc < best->total || (acc == best->total && len < best->length)) {
      best->total = acc;
      best->length = len;
    }
    return;
  }
  if (i + 1 < na && j + 1 < nb) brute_recurse(a, b, w, i + 1, j + 1, acc, len, best);
  if (i + 1 < na) brute_recurse(a, b, w, i + 1, j, acc, len, best);
  if (j + 1 < nb) brute_recurse(a, b, w, i, j + 1, acc, len, best);
}

template <class T>
T rel_tol() {
  return std::is_same<T, float>::value ? T(2e-5) : T(1e-12);
}

TYPED_TEST(Dtw, IdenticalSequencesCostZero) {
  using T = TypeParam;
  std::mt19937 rng(1);
  const Seq<T> a = random_sequence<T>(40, rng);
  for (int band : {0, 3, 40}) {
    const auto r = run(a, a, band);
    EXPECT_EQ(r.cost, T(0)) << band;
    EXPECT_EQ(r.total_cost, T(0));
    EXPECT_EQ(r.path_length, 40);  // the diagonal: the shortest of the zero-cost paths
    EXPECT_FALSE(r.abandoned);
  }
}

TYPED_TEST(Dtw, DuplicatedSamplesAreWarpedAwayExactly) {
  using T = TypeParam;
  std::mt19937 rng(2);
  const Seq<T> a = random_sequence<T>(30, rng);
  Seq<T> b;
  for (std::size_t i = 0; i < a.size(); ++i) {
    b.push_back(a[i]);
    if (i % 3 == 1) b.push_back(a[i]);  // 10 extra samples
  }
  const auto r = run(a, b, 0);  // band widened to |na - nb| = 10
  EXPECT_EQ(r.cost, T(0));
  EXPECT_EQ(r.path_length, 40);
  // The sample-by-sample distance of the common part is large.
  double euclid = 0;
  for (std::size_t i = 0; i < a.size(); ++i) euclid += (a[i] - b[i]).template cast<double>().squaredNorm();
  EXPECT_GT(euclid / double(a.size()), 10.0);
}

TYPED_TEST(Dtw, TimeStretchedCopyIsCloseWhilePlainEuclideanIsNot) {
  using T = TypeParam;
  const int n = 40, m = 50;  // the same curve at 1.25 times the sampling density
  Seq<T> a, b;
  for (int i = 0; i < n; ++i) a.push_back(curve<T>(double(i) / (n - 1)));
  for (int i = 0; i < m; ++i) b.push_back(curve<T>(double(i) / (m - 1)));
  const auto r = run(a, b, 6);
  double euclid = 0;  // sample by sample over the common length, as a lock-step comparison would
  for (int i = 0; i < n; ++i)
    euclid += (a[static_cast<std::size_t>(i)] - b[static_cast<std::size_t>(i)]).template cast<double>().squaredNorm();
  euclid /= n;
  EXPECT_GT(euclid, 20.0);
  EXPECT_LT(double(r.cost), 0.02 * euclid);
  EXPECT_GE(r.path_length, m);
}

TYPED_TEST(Dtw, EqualsTheBruteForceMinimumOverAllWarpingPaths) {
  using T = TypeParam;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> len(1, 6), bands(0, 3);
  for (int trial = 0; trial < 300; ++trial) {
    const Seq<T> a = random_sequence<T>(len(rng), rng), b = random_sequence<T>(len(rng), rng);
    const int band = bands(rng);
    const int na = static_cast<int>(a.size()), nb = static_cast<int>(b.size());
    Brute best;
    brute_recurse(a, b, mfm::dtw_effective_band(na, nb, band), 0, 0, 0.0, 0, &best);
    ASSERT_TRUE(std::isfinite(best.total));
    const auto r = run(a, b, band);
    EXPECT_NEAR(double(r.total_cost), best.total, double(rel_tol<T>()) * (1 + best.total)) << trial;
    EXPECT_EQ(r.path_length, best.length) << trial;
    EXPECT_NEAR(double(r.cost), best.total / best.length, double(rel_tol<T>()) * (1 + best.total)) << trial;
  }
}

TYPED_TEST(Dtw, BandLimitsTheWarp) {
  using T = TypeParam;
  // The same pulse, 10 samples later in b.
  const int n = 40, shift = 10;
  Seq<T> a(n, mfm::Vec3<T>::Zero()), b(n, mfm::Vec3<T>::Zero());
  for (int i = 0; i < 5; ++i) {
    a[static_cast<std::size_t>(8 + i)] = mfm::Vec3<T>(T(10), T(-5), T(i));
    b[static_cast<std::size_t>(8 + shift + i)] = a[static_cast<std::size_t>(8 + i)];
  }
  const auto narrow = run(a, b, 2), enough = run(a, b, shift), wide = run(a, b, n);
  EXPECT_GT(narrow.cost, T(3));
  EXPECT_EQ(enough.cost, T(0));  // the pulse is warped onto itself, the zeros onto zeros
  EXPECT_EQ(wide.cost, T(0));
  const auto almost = run(a, b, shift - 1);
  EXPECT_GT(almost.cost, T(0));
}

TYPED_TEST(Dtw, BandIsWidenedSoThatTheEndIsAlwaysReachable) {
  using T = TypeParam;
  std::mt19937 rng(4);
  const Seq<T> a = random_sequence<T>(10, rng), b = random_sequence<T>(25, rng);
  EXPECT_EQ(mfm::dtw_effective_band(10, 25, 0), 15);
  EXPECT_EQ(mfm::dtw_effective_band(25, 10, 20), 20);
  EXPECT_EQ(mfm::dtw_effective_band(5, 5, -3), 0);
  const auto r = run(a, b, 0);
  EXPECT_TRUE(std::isfinite(r.cost));
  EXPECT_GE(r.path_length, 25);
  EXPECT_LE(r.path_length, 34);
}

TYPED_TEST(Dtw, EarlyAbandonIsExactWhenNotAbandonedAndSafeWhenAbandoned) {
  using T = TypeParam;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> len(5, 60), bands(0, 10);
  std::uniform_real_distribution<double> frac(0.0, 2.0);
  int abandoned = 0, kept = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Seq<T> a = random_sequence<T>(len(rng), rng), b = random_sequence<T>(len(rng), rng);
    const int band = bands(rng);
    const auto full = run(a, b, band);
    ASSERT_TRUE(std::isfinite(full.cost));
    // Just above the full result: never abandoned, bit-for-bit the same.
    const auto above = run(a, b, band, full.cost);
    ASSERT_FALSE(above.abandoned);
    EXPECT_EQ(above.cost, full.cost);
    EXPECT_EQ(above.total_cost, full.total_cost);
    EXPECT_EQ(above.path_length, full.path_length);
    // Far below: abandoned, +inf.
    const auto below = run(a, b, band, T(0.01) * full.cost);
    EXPECT_TRUE(below.abandoned);
    EXPECT_EQ(below.cost, std::numeric_limits<T>::infinity());
    EXPECT_EQ(below.path_length, 0);
    // Anywhere: abandoned only if the full cost is above the threshold; otherwise identical.
    const T thr = T(frac(rng)) * full.cost;
    const auto r = run(a, b, band, thr);
    if (r.abandoned) {
      ++abandoned;
      EXPECT_GT(full.cost, thr);
    } else {
      ++kept;
      EXPECT_EQ(r.cost, full.cost);
      EXPECT_EQ(r.path_length, full.path_length);
    }
  }
  EXPECT_GT(abandoned, 10);
  EXPECT_GT(kept, 10);
  // NaN threshold: never abandons.
  const Seq<T> a = random_sequence<T>(20, rng), b = random_sequence<T>(20, rng);
  EXPECT_FALSE(run(a, b, 3, std::numeric_limits<T>::quiet_NaN()).abandoned);
}

// An abandon threshold for a pair of this cost, by k in 0..99: below the cost (60 %), at it
// (10 %), the largest finite value (5 %), negative (5 %), none (+inf, the rest).
template <class T>
T pick_threshold(T cost, int k, std::uniform_real_distribution<double>& frac, std::mt19937& rng) {
  if (std::isfinite(cost) && k < 60) return T(frac(rng)) * cost;
  if (std::isfinite(cost) && k < 70) return cost;
  if (k < 75) return std::numeric_limits<T>::max();
  if (k < 80) return T(-1);
  return std::numeric_limits<T>::infinity();
}

// dtw() runs the costs alone first and the full kernel only on pairs that survive the abandon
// test: bit for bit the result of the single full pass (detail::dtw_full) on random sequences, on
// small-integer sequences where equal costs and the path-length tie-break are frequent, with
// infinities and NaN, every band and thresholds below, at and above the cost (and overflowing).
TYPED_TEST(Dtw, CostPassFirstGivesTheFullKernelsResultBitForBit) {
  using T = TypeParam;
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> len(1, kCap), bands(0, 14), small(-2, 2), pick(0, 99);
  std::uniform_real_distribution<double> frac(0.0, 1.5);
  int ties = 0, abandoned = 0, kept = 0;
  for (int trial = 0; trial < 800; ++trial) {
    Seq<T> a, b;
    if (trial % 3 == 0) {
      a = random_sequence<T>(len(rng), rng);
      b = random_sequence<T>(len(rng), rng);
    } else {  // small integers: many exactly equal accumulated costs
      for (Seq<T>* q : {&a, &b}) {
        q->resize(static_cast<std::size_t>(len(rng)));
        for (auto& v : *q) v = mfm::Vec3<T>(T(small(rng)), T(small(rng)), T(0));
      }
    }
    if (trial % 10 == 7) (pick(rng) < 50 ? a : b)[0].x() = std::numeric_limits<T>::infinity();
    if (trial % 10 == 8) (pick(rng) < 50 ? a : b).back().y() = std::numeric_limits<T>::quiet_NaN();
    const int band = bands(rng);
    mfm::DtwWorkspace<T, kCap> ws;
    const int na = static_cast<int>(a.size()), nb = static_cast<int>(b.size());
    const auto full = mfm::detail::dtw_full(a.data(), na, b.data(), nb, band, ws);
    const T thr = pick_threshold(full.cost, pick(rng), frac, rng);
    const auto ref = mfm::detail::dtw_full(a.data(), na, b.data(), nb, band, ws, thr);
    const auto got = run(a, b, band, thr);
    ASSERT_EQ(std::memcmp(&got.cost, &ref.cost, sizeof(T)), 0) << trial << ": " << got.cost << " vs " << ref.cost;
    ASSERT_EQ(std::memcmp(&got.total_cost, &ref.total_cost, sizeof(T)), 0) << trial;
    ASSERT_EQ(got.path_length, ref.path_length) << trial;
    ASSERT_EQ(got.abandoned, ref.abandoned) << trial;
    abandoned += ref.abandoned;
    kept += !ref.abandoned && thr < std::numeric_limits<T>::infinity();
    // Optimal paths longer than the shortest possible one (where the tie-break has choices).
    ties += trial % 3 != 0 && std::isfinite(ref.cost) && ref.path_length != std::max(na, nb);
  }
  EXPECT_GT(ties, 50);
  EXPECT_GT(abandoned, 50);
  EXPECT_GT(kept, 50);
}

// The lanes kernel that the matcher runs over several candidates at once: each lane's result is
// bit for bit dtw_full()'s for that pair alone, lanes of different lengths and bands side by side
// (and empty lanes), random and small-integer sequences (equal costs, where the path-length
// tie-break decides) with infinities and NaN, thresholds below, at and above a lane's cost, none,
// as vectors, as the plain loop, and a single lane.
enum class LanesPath { AsBuilt, Loop, Sse2Width };

template <int Lanes, LanesPath Path, class T>
void check_lanes_against_single(std::mt19937& rng, int* abandoned, int* kept, int* mixed, int* ties) {
  std::uniform_int_distribution<int> len(1, kCap), bands(0, 14), small(-2, 2), pick(0, 99);
  std::uniform_real_distribution<double> frac(0.0, 1.5);
  mfm::DtwWorkspace<T, kCap> ws;
  auto lanes = std::make_unique<mfm::DtwLanesWorkspace<T, kCap, Lanes>>();
  for (int trial = 0; trial < 300; ++trial) {
    const bool integers = trial % 3 != 0;
    const bool one_length = trial % 4 == 0;  // as for candidates with every point on the map
    const int n0 = len(rng);
    const auto make = [&](int n) {
      if (!integers) return random_sequence<T>(n, rng);
      Seq<T> q(static_cast<std::size_t>(n));
      for (auto& v : q) v = mfm::Vec3<T>(T(small(rng)), T(small(rng)), T(0));
      return q;
    };
    std::vector<Seq<T>> a, b;
    std::vector<int> band;
    for (int l = 0; l < Lanes; ++l) {
      const int n = one_length ? n0 : (pick(rng) < 5 ? 0 : len(rng));
      a.push_back(make(n));
      b.push_back(make(n));
      band.push_back(bands(rng));
      if (n > 0 && pick(rng) < 5) b.back()[0].x() = std::numeric_limits<T>::infinity();
      if (n > 0 && pick(rng) < 5) a.back().back().y() = std::numeric_limits<T>::quiet_NaN();
      lanes->set_lane(l, a.back().data(), b.back().data(), n, band.back());
    }
    // A threshold around one lane's cost, so that some lanes abandon and others do not.
    const auto one = mfm::detail::dtw_full(a[0].data(), static_cast<int>(a[0].size()), b[0].data(),
                                           static_cast<int>(b[0].size()), band[0], ws);
    const T thr = pick_threshold(one.cost, pick(rng), frac, rng);
    std::array<mfm::DtwResult<T>, Lanes> got;
    unsigned mask = 0;
    if constexpr (Path == LanesPath::AsBuilt) mask = mfm::dtw_lanes(thr, *lanes, got.data());
    if constexpr (Path == LanesPath::Loop) mask = mfm::detail::dtw_lanes_impl<false>(thr, *lanes, got.data());
    if constexpr (Path == LanesPath::Sse2Width) mask = mfm::detail::dtw_lanes_impl<true, 16>(thr, *lanes, got.data());
    ASSERT_EQ(mask >> Lanes, 0u) << trial;  // no bits beyond the lanes
    int n_abandoned = 0;
    for (int l = 0; l < Lanes; ++l) {
      const auto& g = got[static_cast<std::size_t>(l)];
      const std::size_t sl = static_cast<std::size_t>(l);
      const int n = static_cast<int>(a[sl].size());
      const auto ref = mfm::detail::dtw_full(a[sl].data(), n, b[sl].data(), n, band[sl], ws, thr);
      const std::string where = "trial " + std::to_string(trial) + " lane " + std::to_string(l) + " n " + std::to_string(n);
      ASSERT_EQ(std::memcmp(&g.cost, &ref.cost, sizeof(T)), 0) << where << ": " << g.cost << " vs " << ref.cost;
      ASSERT_EQ(std::memcmp(&g.total_cost, &ref.total_cost, sizeof(T)), 0) << where;
      ASSERT_EQ(g.path_length, ref.path_length) << where;
      ASSERT_EQ(g.abandoned, ref.abandoned) << where;
      ASSERT_EQ(((mask >> l) & 1u) != 0, ref.abandoned) << where;
      n_abandoned += ref.abandoned;
      *ties += integers && std::isfinite(ref.cost) && ref.path_length != n;
    }
    *abandoned += n_abandoned;
    *kept += Lanes - n_abandoned;
    *mixed += n_abandoned > 0 && n_abandoned < Lanes;
  }
}

TYPED_TEST(Dtw, LanesGiveEachPairsOwnResultBitForBit) {
  using T = TypeParam;
  std::mt19937 rng(21);
  int abandoned = 0, kept = 0, mixed = 0, ties = 0;
  // dtw_lanes() as built (vector lanes where the compiler has them, AVX2 where the CPU has it),
  // the plain loop over the lanes, 16-byte vectors, and a single lane.
  EXPECT_TRUE(mfm::detail::kDtwVectorLanes) << "GCC builds the vector lanes";
  check_lanes_against_single<8, LanesPath::AsBuilt, T>(rng, &abandoned, &kept, &mixed, &ties);
  check_lanes_against_single<8, LanesPath::Loop, T>(rng, &abandoned, &kept, &mixed, &ties);
  check_lanes_against_single<8, LanesPath::Sse2Width, T>(rng, &abandoned, &kept, &mixed, &ties);
  check_lanes_against_single<1, LanesPath::AsBuilt, T>(rng, &abandoned, &kept, &mixed, &ties);
#ifdef MFM_DTW_AVX2_DISPATCH
  // The AVX2 copy is what dtw_lanes() ran above where the CPU has it; say which.
  std::printf("dtw_lanes ran %s\n", mfm::detail::dtw_cpu_has_avx2() ? "the AVX2 copy" : "the build's vectors");
#endif
  EXPECT_GT(abandoned, 200);
  EXPECT_GT(kept, 200);
  EXPECT_GT(mixed, 30);  // batches where the lanes disagree
  EXPECT_GT(ties, 100);  // optimal paths longer than the shortest: the tie-break had choices
}

TYPED_TEST(Dtw, IsExactlySymmetric) {
  using T = TypeParam;
  std::mt19937 rng(6);
  std::uniform_int_distribution<int> len(1, 64), bands(0, 12);
  for (int trial = 0; trial < 100; ++trial) {
    const Seq<T> a = random_sequence<T>(len(rng), rng), b = random_sequence<T>(len(rng), rng);
    const int band = bands(rng);
    const auto ab = run(a, b, band), ba = run(b, a, band);
    EXPECT_EQ(ab.cost, ba.cost) << trial;
    EXPECT_EQ(ab.total_cost, ba.total_cost) << trial;
    EXPECT_EQ(ab.path_length, ba.path_length) << trial;
  }
}

TYPED_TEST(Dtw, NoPathGivesInfinityNeverNaN) {
  using T = TypeParam;
  std::mt19937 rng(7);
  const Seq<T> a = random_sequence<T>(10, rng);
  const Seq<T> too_long = random_sequence<T>(kCap + 1, rng);
  const T inf = std::numeric_limits<T>::infinity();
  mfm::DtwWorkspace<T, kCap> ws;
  EXPECT_EQ(mfm::dtw(a.data(), 0, a.data(), 10, 3, ws).cost, inf);
  EXPECT_EQ(mfm::dtw(a.data(), 10, a.data(), 0, 3, ws).path_length, 0);
  EXPECT_EQ((mfm::dtw<T, kCap>(nullptr, 0, nullptr, 0, 3, ws).cost), inf);
  EXPECT_EQ(run(a, too_long, 3).cost, inf);
  // A capacity-sized pair is fine.
  const Seq<T> full = random_sequence<T>(kCap, rng);
  EXPECT_TRUE(std::isfinite(run(full, full, 0).cost));
  Seq<T> bad = a;
  bad[4] = mfm::Vec3<T>(std::numeric_limits<T>::quiet_NaN(), T(0), T(0));
  const auto r = run(a, bad, 2);
  EXPECT_EQ(r.cost, inf);
  EXPECT_FALSE(std::isnan(r.total_cost));
  bad[4] = mfm::Vec3<T>(inf, T(0), T(0));
  EXPECT_EQ(run(bad, a, 20).cost, inf);
}

TYPED_TEST(Dtw, NoHeapAllocation) {
  using T = TypeParam;
  std::mt19937 rng(8);
  const Seq<T> a = random_sequence<T>(50, rng), b = random_sequence<T>(45, rng);
  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live());
  mfm::DtwWorkspace<T, kCap> ws;
  T sum = T(0);
  const int allocations = mfm_test::eigen_allocations_in([&] {
    for (int band = 0; band < 10; ++band) sum += mfm::dtw(a.data(), 50, b.data(), 45, band, ws).cost;
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
