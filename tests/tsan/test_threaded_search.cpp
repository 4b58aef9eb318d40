// ThreadSanitizer over the threaded search (`./build.sh tsan`, docs/architecture.md "Threads"):
// the library's ThreadPool (src/match/thread_pool.cpp) driving the core's candidate search in a
// Locator and in a HypothesisBank's seeding search, each against the serial result, and the pool
// itself over many runs of varying size. Built only in a tree configured with -DMFM_TSAN=ON; in
// double only (the threading does not depend on the scalar).
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "core/locator_test_walk.hpp"
#include "mfm/hypothesis_bank.hpp"
#include "mfm/locator.hpp"
#include "mfm/match/thread_pool.hpp"

namespace {

using locator_test::Sample;
using locator_test::SimWalk;
using T = double;

// Every task of every run runs once, whatever the number of tasks against the pool's threads;
// the tasks' writes (one slot per index, unsynchronised) are ordered by the pool's handover.
TEST(ThreadPoolTsan, EveryTaskOfEveryRunRunsOnce) {
  mfm::match::ThreadPool pool(3);
  ASSERT_EQ(pool.workers(), 3);
  std::vector<int> hits(40, 0);
  std::vector<int> expected(40, 0);
  for (int run = 0; run < 300; ++run) {
    const int count = 1 + (run * 7) % 40;
    for (int i = 0; i < count; ++i) ++expected[static_cast<std::size_t>(i)];
    pool.run(count, [](void* c, int i) { ++(*static_cast<std::vector<int>*>(c))[static_cast<std::size_t>(i)]; }, &hits);
  }
  EXPECT_EQ(hits, expected);
}

mfm::LocatorParams<T> amfm_params() {
  mfm::LocatorParams<T> p;
  p.mode = mfm::LocateMode::kAmfmPdr;
  return p;
}

/// Positions of every output epoch of `loc` fed the whole walk.
template <class L>
std::vector<Eigen::Vector2d> positions(L& loc, const std::vector<Sample>& samples) {
  std::vector<Eigen::Vector2d> p;
  typename L::Epoch e;
  typename L::Event ev;
  for (const Sample& s : samples) {
    locator_test::push(loc, s);
    while (loc.pop_epoch(&e)) p.push_back(e.p_n_m.template head<2>().template cast<double>());
    while (loc.pop_event(&ev)) {
    }
  }
  return p;
}

mfm::LocatorStart<T> start_of(const SimWalk& w) {
  mfm::LocatorStart<T> s;
  s.t_s = 9.0;
  s.p_xy_m = w.start_xy_m();
  s.sigma_m = 1.0;
  s.heading_rad = w.start_heading_rad() + 8 * kDeg;
  s.heading_sigma_rad = 10 * kDeg;
  return s;
}

// A Locator whose searches go to the pool: the same epochs as on the calling thread.
TEST(ThreadedSearchTsan, LocatorOnThePoolGivesTheSerialResult) {
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  mfm::match::ThreadPool pool(2);
  auto serial = std::make_unique<mfm::Locator<T>>(amfm_params(), map.view(), start_of(w));
  auto pooled = std::make_unique<mfm::Locator<T>>(amfm_params(), map.view(), start_of(w), &pool);
  const auto a = positions(*serial, samples);
  const auto b = positions(*pooled, samples);
  ASSERT_GT(pooled->counters().fixes, 5);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "epoch " << i;
}

// A bank started from a displaced position without a heading: its tile seeding search and its
// hypotheses' searches on the pool (copies of one scout, made and pruned while the pool runs
// between pushes). The walk's first 25 s (the seeds at about 16 s and their first rounds): TSan is slow.
TEST(ThreadedSearchTsan, SeededBankOnThePoolGivesTheSerialResult) {
  const SimWalk w;
  auto samples = w.samples();
  samples.erase(std::remove_if(samples.begin(), samples.end(), [](const Sample& s) { return s.t_s > 25.0; }),
                samples.end());
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  bp.acquisition = mfm::SeedAcquisition::Tiles;  // the tile search runs on the pool (the particles do not)
  bp.seeds = 6;
  mfm::LocatorStart<T> start = start_of(w);
  start.p_xy_m += mfm::Vec2<T>(2.0, -1.5);
  start.sigma_m = 2.0;
  start.heading_sigma_rad = kPiD;
  mfm::match::ThreadPool pool(2);
  auto serial = std::make_unique<mfm::HypothesisBank<T>>(amfm_params(), bp, map.view(), start);
  auto pooled = std::make_unique<mfm::HypothesisBank<T>>(amfm_params(), bp, map.view(), start, &pool);
  ASSERT_TRUE(pooled->is_valid()) << pooled->invalid_reason();
  const auto a = positions(*serial, samples);
  const auto b = positions(*pooled, samples);
  ASSERT_GE(pooled->seeds_made(), 1);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "epoch " << i;
}

}  // namespace
