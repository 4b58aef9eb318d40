// Replays recorded candidate searches (`mfm_locate --dump-searches FILE`, io/search_dump.hpp)
// through the matcher, kernel against kernel, in one run:
//
//   mfm_bench_replay [--benchmark_... flags] [--no-check] DUMP.json...
//
// (DUMP_SEARCHES=1 tools/regress_trajectories.sh makes the dumps of the 36 shared walks.)
//
//   kernel:0  a map lookup per point and candidate, one DTW at a time (MatchParams cell_aligned,
//             prefilter and batched_dtw off: the reference path)
//   kernel:1  cell-aligned scoring with the prefilter, one DTW at a time
//   kernel:2  the default: cell-aligned, prefilter, kMatchLanes DTWs at once
//   threads:N the search on N workers of a ThreadPool (search_candidates(), as mfm_locate runs it)
//
// Before timing, every search is checked: kernels 1 and 2 give kernel 0's best candidate and its
// evaluated and skipped counts, and its best and second-best scores to 1e-9 relative (a lookup
// and the cell-aligned weights round differently); kernels 1 and 2 give the same bit for bit, on
// any number of threads. A mismatch ends the run with exit status 1 before any benchmark runs.
//
// Counters per benchmark: searches, candidates per pass (evaluated on the map, skipped off it), and per search the fastest of the
// iterations: median_ms, mean_ms, worst_ms. One prepare() and search() per search and kernel is
// timed; the refinement (finish()) is the same for every kernel and left out.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "mfm/io/search_dump.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/match/mfm_run.hpp"
#include "mfm/match/thread_pool.hpp"
#include "mfm/matcher.hpp"
#include "mfm/search_executor.hpp"

namespace {

constexpr int kCap = mfm::match::kProfileCapacity;
constexpr std::size_t kWorkers = 8;
using Matcher = mfm::MagMatcher<double, kCap>;
using Workspaces = std::array<mfm::MatchWorkspace<double, kCap>, kWorkers>;

struct Replay {
  std::map<std::string, mfm::map::MagneticMap> maps;
  struct Search {
    const mfm::map::MagneticMap* map = nullptr;
    mfm::MatchParams<double> params;
    mfm::io::RecordedSearch input;
  };
  std::vector<Search> searches;
};

Replay& replay() {
  static Replay r;
  return r;
}

mfm::MatchParams<double> kernel_params(mfm::MatchParams<double> p, int kernel) {
  p.cell_aligned = kernel >= 1;
  p.prefilter = kernel >= 1;
  p.batched_dtw = kernel >= 2;
  return p;
}

/// prepare() and the search of one recorded search with one kernel on `executor` (nullptr: this
/// thread). Returns false if prepare() refuses it.
bool run_search(const Replay::Search& s, int kernel, Matcher& m, mfm::SearchExecutor* executor, Workspaces& ws,
                mfm::MatchSearchResult<double>* out) {
  const auto& in = s.input;
  if (m.prepare(s.map->view(), in.points.data(), static_cast<int>(in.points.size()), in.P_search_xy_m2,
                in.heading_sigma_rad, kernel_params(s.params, kernel)) != mfm::MatchStatus::Ok)
    return false;
  *out = mfm::search_candidates(m, executor, ws);
  return true;
}

bool close(double a, double b) {
  if (a == b) return true;  // also both +inf
  return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

/// The check of the file comment; prints each mismatch, returns their number.
int check_all(mfm::SearchExecutor* two) {
  auto m = std::make_unique<Matcher>();
  auto ws = std::make_unique<Workspaces>();
  int bad = 0;
  long candidates = 0;
  const auto& searches = replay().searches;
  for (std::size_t i = 0; i < searches.size(); ++i) {
    mfm::MatchSearchResult<double> r[4];
    bool ok[4];
    for (int k = 0; k < 3; ++k) ok[k] = run_search(searches[i], k, *m, nullptr, *ws, &r[k]);
    ok[3] = run_search(searches[i], 2, *m, two, *ws, &r[3]);
    candidates += m->candidate_count();
    const auto same = [](const mfm::MatchSearchResult<double>& a, const mfm::MatchSearchResult<double>& b, bool exact) {
      const bool scores = exact ? a.best_score == b.best_score && a.second_score == b.second_score
                                : close(a.best_score, b.best_score) && close(a.second_score, b.second_score);
      return a.best_index == b.best_index && a.evaluated == b.evaluated && a.skipped == b.skipped && scores;
    };
    const bool agree = ok[0] == ok[1] && ok[0] == ok[2] && ok[0] == ok[3] &&
                       (!ok[0] || (same(r[0], r[1], false) && same(r[1], r[2], true) && same(r[2], r[3], true)));
    if (!agree) {
      ++bad;
      std::fprintf(stderr, "replay: search %zu (t %.3f s): kernels disagree: best %d/%d/%d/%d, second %.10g/%.10g/%.10g/%.10g\n",
                   i, searches[i].input.t_s, r[0].best_index, r[1].best_index, r[2].best_index, r[3].best_index,
                   r[0].second_score, r[1].second_score, r[2].second_score, r[3].second_score);
    }
  }
  std::fprintf(stderr, "replay: %zu searches (%ld candidates): %d mismatches between the kernels\n", searches.size(),
               candidates, bad);
  return bad;
}

void BM_Replay(benchmark::State& state) {
  const int kernel = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const auto& searches = replay().searches;
  std::unique_ptr<mfm::match::ThreadPool> pool;
  if (threads > 1) pool = std::make_unique<mfm::match::ThreadPool>(threads);
  auto m = std::make_unique<Matcher>();
  auto ws = std::make_unique<Workspaces>();
  std::vector<double> fastest(searches.size(), 1e300);
  double candidates = 0, evaluated = 0, skipped = 0;
  mfm::MatchSearchResult<double> r;
  for (auto _ : state) {
    candidates = evaluated = skipped = 0;
    for (std::size_t i = 0; i < searches.size(); ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      run_search(searches[i], kernel, *m, pool.get(), *ws, &r);
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      benchmark::DoNotOptimize(r);
      fastest[i] = std::min(fastest[i], dt);
      candidates += m->candidate_count();
      evaluated += r.evaluated;
      skipped += r.skipped;
    }
  }
  std::vector<double> sorted = fastest;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0;
  for (double v : sorted) sum += v;
  const std::size_t n = sorted.size();
  state.counters["searches"] = static_cast<double>(n);
  state.counters["candidates"] = candidates;
  state.counters["evaluated"] = evaluated;  // on the map (scored or abandoned)
  state.counters["skipped"] = skipped;      // off it
  state.counters["median_ms"] = n ? 1e3 * (n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2])) : 0.0;
  state.counters["mean_ms"] = n ? 1e3 * sum / static_cast<double>(n) : 0.0;
  state.counters["worst_ms"] = n ? 1e3 * sorted.back() : 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (argc < 2) {
    std::fprintf(stderr, "usage: mfm_bench_replay [--benchmark_... flags] DUMP.json... (from mfm_locate --dump-searches)\n");
    return 2;
  }
  // --no-check: straight to the benchmarks (e.g. to profile one kernel).
  bool check = true;
  int first = 1;
  if (std::string(argv[1]) == "--no-check") {
    check = false;
    first = 2;
  }
  try {
    Replay& r = replay();
    for (int a = first; a < argc; ++a) {
      const mfm::io::SearchDump d = mfm::io::read_search_dump(argv[a]);
      auto it = r.maps.find(d.map_file);
      if (it == r.maps.end()) it = r.maps.emplace(d.map_file, mfm::map::read_map(d.map_file)).first;
      for (const auto& s : d.searches) r.searches.push_back({&it->second, d.params, s});
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mfm_bench_replay: %s\n", e.what());
    return 1;
  }
  {
    mfm::match::ThreadPool two(2);
    if (check && check_all(&two) != 0) return 1;
  }
  for (const int kernel : {0, 1, 2})
    benchmark::RegisterBenchmark("BM_Replay", BM_Replay)->ArgNames({"kernel", "threads"})->Args({kernel, 1})->Unit(benchmark::kSecond);
  benchmark::RegisterBenchmark("BM_Replay", BM_Replay)->ArgNames({"kernel", "threads"})->Args({2, 2})->Unit(benchmark::kSecond);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
