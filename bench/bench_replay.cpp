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
// BM_DtwPairs: the DTW kernels alone on the searches' own pairs (see dtw_pairs()); --write-pairs
// FILE writes them for bench/dtw_dtaidistance.py (dtaidistance's C loop on the same pairs).
// BM_WholeFloor: one update searched over the whole floor (every cell and heading; see there).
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
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "mfm/dtw.hpp"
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

/// The DTW's own pairs: per search, the first kMatchLanes candidates with every point on the map
/// (the differential observed profile against each one's differential reference profile, the
/// matcher's band), as search() compares them.
struct DtwPair {
  std::vector<mfm::Vec3<double>> a, b;
  int band = 0;
  mfm::DtwResult<double> full;  ///< detail::dtw_full(), no threshold
};

const std::vector<DtwPair>& dtw_pairs() {
  static const std::vector<DtwPair> pairs = [] {
    std::vector<DtwPair> out;
    auto m = std::make_unique<Matcher>();
    auto ws = std::make_unique<mfm::DtwWorkspace<double, kCap>>();
    for (const auto& s : replay().searches) {
      const auto& in = s.input;
      const mfm::MatchParams<double> p = kernel_params(s.params, 2);
      if (m->prepare(s.map->view(), in.points.data(), static_cast<int>(in.points.size()), in.P_search_xy_m2,
                     in.heading_sigma_rad, p) != mfm::MatchStatus::Ok)
        continue;
      const int k = m->point_count();
      std::vector<mfm::Vec3<double>> obs(static_cast<std::size_t>(k)), ref(obs), d_obs(obs), d_ref(obs);
      const auto first = in.points.size() - static_cast<std::size_t>(k);
      for (int j = 0; j < k; ++j) obs[static_cast<std::size_t>(j)] = in.points[first + static_cast<std::size_t>(j)].m_b_uT;
      const int n = Matcher::differential(p.differential, obs.data(), k, d_obs.data());
      int taken = 0;
      for (int c = 0; c < m->candidate_count() && taken < mfm::kMatchLanes; ++c) {
        bool ok = true;
        for (int j = 0; j < k && ok; ++j)
          ok = m->reference_field_b(m->candidate_xi(c), j, &ref[static_cast<std::size_t>(j)]) == mfm::MapLookupStatus::Ok;
        if (!ok) continue;
        Matcher::differential(p.differential, ref.data(), k, d_ref.data());
        DtwPair pair;
        pair.a.assign(d_obs.begin(), d_obs.begin() + n);
        pair.b.assign(d_ref.begin(), d_ref.begin() + n);
        pair.band = static_cast<int>(std::ceil(p.dtw_band_fraction * n));
        pair.full = mfm::detail::dtw_full(pair.a.data(), n, pair.b.data(), n, pair.band, *ws);
        out.push_back(std::move(pair));
        ++taken;
      }
    }
    return out;
  }();
  return pairs;
}

double pair_cells(const DtwPair& p) {
  const int n = static_cast<int>(p.a.size()), w = p.band;
  double cells = 0;
  for (int i = 1; i <= n; ++i) cells += std::min(n, i + w) - std::max(1, i - w) + 1;
  return cells;
}

/// The DTW kernels on dtw_pairs(), no threshold (every cell computed): kernel 0 the single pass
/// with path lengths (detail::dtw_full), 2 dtw_lanes() in batches of kMatchLanes pairs. Counter
/// s_per_cell; the lanes' results are checked against dtw_full() bit for bit.
void BM_DtwPairs(benchmark::State& state) {
  const auto& pairs = dtw_pairs();
  const int kernel = static_cast<int>(state.range(0));
  constexpr int kLanes = mfm::kMatchLanes;
  auto ws = std::make_unique<mfm::DtwWorkspace<double, kCap>>();
  auto lanes = std::make_unique<mfm::DtwLanesWorkspace<double, kCap, kLanes>>();
  std::array<mfm::DtwResult<double>, kLanes> out;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double cells = 0, sum = 0;
  for (const auto& p : pairs) cells += pair_cells(p);
  const std::size_t batches = pairs.size() / kLanes;
  for (auto _ : state) {
    if (kernel == 2) {
      for (std::size_t q = 0; q < batches; ++q) {
        for (int l = 0; l < kLanes; ++l) {
          const DtwPair& p = pairs[q * kLanes + static_cast<std::size_t>(l)];
          lanes->set_lane(l, p.a.data(), p.b.data(), static_cast<int>(p.a.size()), p.band);
        }
        mfm::dtw_lanes(kInf, *lanes, out.data());
        for (int l = 0; l < kLanes; ++l) {
          if (out[static_cast<std::size_t>(l)].total_cost != pairs[q * kLanes + static_cast<std::size_t>(l)].full.total_cost)
            return state.SkipWithError("the lanes differ from dtw_full");
          sum += out[static_cast<std::size_t>(l)].cost;
        }
      }
    } else {
      for (std::size_t q = 0; q < batches * kLanes; ++q) {
        const DtwPair& p = pairs[q];
        const int n = static_cast<int>(p.a.size());
        sum += mfm::detail::dtw_full(p.a.data(), n, p.b.data(), n, p.band, *ws).cost;
      }
    }
    benchmark::DoNotOptimize(sum);
  }
  double timed_cells = 0;
  for (std::size_t q = 0; q < batches * kLanes; ++q) timed_cells += pair_cells(pairs[q]);
  state.counters["pairs"] = static_cast<double>(batches * kLanes);
  state.counters["cells_per_pair"] = timed_cells / static_cast<double>(std::max<std::size_t>(1, batches * kLanes));
  state.counters["s_per_cell"] =
      benchmark::Counter(timed_cells, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

/// --write-pairs FILE: dtw_pairs() as text for bench/dtw_dtaidistance.py: per pair a line
/// "n band total_cost" (dtw_full's D(n, n), %.17g) and n lines of a then n lines of b (x y z).
void write_pairs(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error(path + ": cannot write");
  for (const auto& p : dtw_pairs()) {
    std::fprintf(f, "%zu %d %.17g\n", p.a.size(), p.band, p.full.total_cost);
    for (const auto* seq : {&p.a, &p.b})
      for (const auto& v : *seq) std::fprintf(f, "%.17g %.17g %.17g\n", v[0], v[1], v[2]);
  }
  if (std::fclose(f) != 0) throw std::runtime_error(path + ": write failed");
}

/// A whole-floor search for one update (3/6's start without a position): the first recorded
/// search on each map, its profile moved so that its last point is at the centre of the map,
/// every translation of one cell that puts that point on the map's extent and every heading at
/// 1 deg (the rotation step of the dump). Counter: candidates of the window.
void BM_WholeFloor(benchmark::State& state) {
  const auto& searches = replay().searches;
  const std::size_t which = static_cast<std::size_t>(state.range(0));
  std::vector<const Replay::Search*> firsts;
  for (const auto& s : searches) {
    bool seen = false;
    for (const auto* f : firsts) seen = seen || f->map == s.map;
    if (!seen) firsts.push_back(&s);
  }
  if (which >= firsts.size()) return state.SkipWithError("no such map among the dumps");
  const Replay::Search& s = *firsts[which];
  const mfm::GridGeometry<double>& g = s.map->geometry();
  const Eigen::Vector2d centre(g.x0_m + 0.5 * g.cell_m * (g.nx - 1), g.y0_m + 0.5 * g.cell_m * (g.ny - 1));
  std::vector<mfm::MagProfilePoint<double>> points = s.input.points;
  const Eigen::Vector2d shift = centre - points.back().p_xy_m;
  for (auto& q : points) q.p_xy_m += shift;
  mfm::MatchParams<double> p = s.params;
  p.min_halfwidth_m = p.max_halfwidth_m = 0.5 * g.cell_m * std::max(g.nx - 1, g.ny - 1);
  p.min_rotation_halfwidth_rad = p.max_rotation_halfwidth_rad = mfm::kPi<double> - 0.5 * p.rotation_step_rad;
  const int threads = static_cast<int>(state.range(1));
  std::unique_ptr<mfm::match::ThreadPool> pool;
  if (threads > 1) pool = std::make_unique<mfm::match::ThreadPool>(threads);
  auto m = std::make_unique<Matcher>();
  auto ws = std::make_unique<Workspaces>();
  mfm::MatchSearchResult<double> r;
  for (auto _ : state) {
    if (m->prepare(s.map->view(), points.data(), static_cast<int>(points.size()), Eigen::Matrix2d::Identity(), 0.0, p) !=
        mfm::MatchStatus::Ok)
      return state.SkipWithError("the whole-floor window was refused");
    r = mfm::search_candidates(*m, pool.get(), *ws);
    benchmark::DoNotOptimize(r);
  }
  state.counters["candidates"] = m->candidate_count();
  state.counters["evaluated"] = r.evaluated;
  state.counters["prefilter"] = m->prefilter_active();
  state.counters["map_cells"] = g.nx * g.ny;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (argc < 2) {
    std::fprintf(stderr, "usage: mfm_bench_replay [--benchmark_... flags] DUMP.json... (from mfm_locate --dump-searches)\n");
    return 2;
  }
  // --no-check: straight to the benchmarks (e.g. to profile one kernel). --write-pairs FILE: the
  // DTW pairs for bench/dtw_dtaidistance.py, and nothing else.
  bool check = true;
  std::string pairs_file;
  int first = 1;
  for (; first < argc; ++first) {
    const std::string a = argv[first];
    if (a == "--no-check") {
      check = false;
    } else if (a == "--write-pairs" && first + 1 < argc) {
      pairs_file = argv[++first];
    } else {
      break;
    }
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
  if (!pairs_file.empty()) {
    try {
      write_pairs(pairs_file);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "mfm_bench_replay: %s\n", e.what());
      return 1;
    }
    std::fprintf(stderr, "mfm_bench_replay: wrote %zu DTW pairs to %s\n", dtw_pairs().size(), pairs_file.c_str());
    return 0;
  }
  {
    mfm::match::ThreadPool two(2);
    if (check && check_all(&two) != 0) return 1;
  }
  for (const int kernel : {0, 1, 2})
    benchmark::RegisterBenchmark("BM_Replay", BM_Replay)->ArgNames({"kernel", "threads"})->Args({kernel, 1})->Unit(benchmark::kSecond);
  benchmark::RegisterBenchmark("BM_Replay", BM_Replay)->ArgNames({"kernel", "threads"})->Args({2, 2})->Unit(benchmark::kSecond);
  for (const int kernel : {0, 2})
    benchmark::RegisterBenchmark("BM_DtwPairs", BM_DtwPairs)->ArgName("kernel")->Arg(kernel)->UseRealTime();
  for (int map = 0; map < static_cast<int>(replay().maps.size()); ++map)
    for (const int threads : {1, 2})
      benchmark::RegisterBenchmark("BM_WholeFloor", BM_WholeFloor)
          ->ArgNames({"map", "threads"})
          ->Args({map, threads})
          ->Unit(benchmark::kSecond)
          ->UseRealTime();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
