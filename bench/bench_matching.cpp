// PDR and magnetic matching cost, read as ratios within one run (the machine is shared and noisy;
// absolute seconds mean little). Every benchmark measures wall (real) time, so all ratios below
// compare like with like, the threaded search included.
//   BM_MatchUpdate/threads:1 / BM_PdrEpoch      PDR epochs one matching update costs (a 44-point
//                                               profile, ~11k candidates): with 100 Hz epochs and
//                                               an update every 2 m, the matching's share of the load
//   BM_MatchUpdate threads:1 / threads:2        speed-up of the candidate search on two threads (persistent pool)
//   BM_MatchUpdateWide / BM_MatchUpdate/threads:1
//                                               cost of a wide window (10 m clamp, +-21 deg,
//                                               ~193k candidates) against the default one; compare
//                                               with the ratio of their `candidates` counters
//   BM_MatchUpdateCorridors kernel:0 / kernel:2 the search with a lookup per point (as it was)
//                                               against cell-aligned scoring with the prefilter, on
//                                               a map of two corridors (most candidates off it)
//   BM_Dtw kernel:0 / kernel:1 / kernel:2       DTW with path lengths in one pass, the costs alone
//                                               first, and 8 pairs at once (lanes), without a
//                                               threshold and with one (threshold:1) that 95 % of
//                                               the pairs exceed
//   BM_LocateWalk mode:amfm-pdr / mode:pdr      whole-walk cost of matching on top of the PDR
//                                               (the difference is about attempts x one update)
//   BM_ParticlePoint particles:N / BM_MatchUpdate/threads:1
//                                               one profile point of the particle filter (every
//                                               0.3 m) against one matching update (every 2 m):
//                                               times 6.7 the ratio per metre walked (16 384
//                                               particles acquire, 4 096 track)
//   realtime_factor (BM_LocateWalk)             simulated walk seconds processed per wall second
//                                               (> 1: faster than real time; one search thread)
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "mfm/dtw.hpp"
#include "mfm/frames.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/match/mfm_run.hpp"
#include "mfm/match/thread_pool.hpp"
#include "mfm/search_executor.hpp"
#include "mfm/matcher.hpp"
#include "mfm/particle_filter.hpp"
#include "mfm/pdr.hpp"
#include "mfm/sim/scenario.hpp"

namespace {

constexpr double kPiD = mfm::kPi<double>;
constexpr double kDeg = kPiD / 180.0;
constexpr double kG = 9.80665;

using Vec2d = Eigen::Vector2d;
using Vec3d = Eigen::Vector3d;
using Mat3d = Eigen::Matrix3d;

Mat3d rot_z(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitZ()).toRotationMatrix(); }
Mat3d rot_x(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitX()).toRotationMatrix(); }
Mat3d rot_y(double a) { return Eigen::AngleAxisd(a, Vec3d::UnitY()).toRotationMatrix(); }

// ---------------------------------------------------------------------------------------------
// PDR epoch

/// One PDR epoch on a hand-held walking stream (phone in the reading pose, pitched 50 deg, 1.8 Hz
/// steps of +-1.5 m/s^2 vertical and +-0.5 m/s^2 forward, a slight roll sway, small noise), in the
/// steady state: aligned on 1 s of rest, then 10 s of walking before the timing starts. The
/// stream repeats every 10 s (whole periods of every component), so it is precomputed.
void BM_PdrEpoch(benchmark::State& state) {
  constexpr double dt = 0.01;
  constexpr int kPeriod = 1000;  // 10 s at 100 Hz: 18 steps, 9 sway periods
  const double yaw = 0.4, f_step = 1.8, f_sway = 0.9;
  const Mat3d C_b_n = rot_z(yaw) * rot_x(50 * kDeg);
  const Vec3d fwd(std::cos(yaw), std::sin(yaw), 0.0);  // device heading direction in the plane (approx.)
  std::mt19937 rng(7);
  std::normal_distribution<double> n_acc(0.0, 0.05), n_gyr(0.0, 0.002);
  std::vector<Vec3d> f_walk(kPeriod), w_walk(kPeriod);
  for (int k = 0; k < kPeriod; ++k) {
    const double t = dt * k;
    const double ph = 2 * kPiD * f_step * t;
    const Vec3d f_n = Vec3d(0, 0, kG + 1.5 * std::sin(ph)) + 0.5 * std::sin(ph + 0.5 * kPiD) * fwd;
    f_walk[static_cast<std::size_t>(k)] = C_b_n.transpose() * f_n + Vec3d(n_acc(rng), n_acc(rng), n_acc(rng));
    w_walk[static_cast<std::size_t>(k)] =
        Vec3d(0.0, 0.05 * std::sin(2 * kPiD * f_sway * t), 0.0) + Vec3d(n_gyr(rng), n_gyr(rng), n_gyr(rng));
  }

  auto pdr = std::make_unique<mfm::Pdr<double>>();
  pdr->set_start(Vec3d::Zero(), yaw, 5 * kDeg);
  std::int64_t k = 0;
  mfm::ImuEpoch<double> e;
  const Vec3d f_rest = C_b_n.transpose() * Vec3d(0, 0, kG);
  for (; k < 100; ++k) {  // 1 s at rest: alignment
    e.t_s = dt * double(k);
    e.f_b_mps2 = f_rest + Vec3d(n_acc(rng), n_acc(rng), n_acc(rng)) * 0.1;
    e.w_b_radps = Vec3d(n_gyr(rng), n_gyr(rng), n_gyr(rng)) * 0.1;
    pdr->push(e);
  }
  mfm::PdrEpochResult<double> r;
  for (std::int64_t j = 0; j < kPeriod; ++j, ++k) {  // 10 s of walking
    e.t_s = dt * double(k);
    e.f_b_mps2 = f_walk[static_cast<std::size_t>(j % kPeriod)];
    e.w_b_radps = w_walk[static_cast<std::size_t>(j % kPeriod)];
    r = pdr->push(e);
  }
  if (!pdr->aligned() || r.motion != mfm::PdrMotion::Walking || pdr->counters().steps < 10)
    return state.SkipWithError("the synthetic stream did not reach the walking steady state");

  const long steps_before = pdr->counters().steps;
  std::int64_t j = 0;
  for (auto _ : state) {
    e.t_s = dt * double(k++);
    e.f_b_mps2 = f_walk[static_cast<std::size_t>(j)];
    e.w_b_radps = w_walk[static_cast<std::size_t>(j)];
    if (++j == kPeriod) j = 0;
    r = pdr->push(e);
    benchmark::DoNotOptimize(r);
  }
  benchmark::DoNotOptimize(pdr->position_n_m());
  state.SetItemsProcessed(state.iterations());
  // Steps detected per timed epoch (1.8 Hz at 100 Hz: 0.018 if the detector keeps up).
  state.counters["steps_per_epoch"] =
      benchmark::Counter(double(pdr->counters().steps - steps_before) / double(std::max<std::int64_t>(1, state.iterations())));
}
BENCHMARK(BM_PdrEpoch)->UseRealTime();

// ---------------------------------------------------------------------------------------------
// One matching update on a synthetic map

/// Synthetic field [uT] (east, north, up): an Earth-like constant plus smooth anomalies with
/// length scales of 1.5-5 m (gradients of a few uT/m, as indoors).
Vec3d synthetic_field(double x, double y) {
  Vec3d B(5.0, 20.0, -40.0);
  B.x() += 8 * std::sin(0.9 * x + 0.3) * std::cos(0.7 * y) + 6 * std::exp(-((x - 20) * (x - 20) + (y - 22) * (y - 22)) / 8);
  B.y() += 7 * std::cos(0.6 * x - 0.4 * y + 1.0) + 5 * std::sin(1.3 * y + 0.2 * x);
  B.z() += 10 * std::sin(0.5 * x + 0.8 * y) * std::cos(1.1 * x - 0.2 * y) -
           8 * std::exp(-((x - 26) * (x - 26) + (y - 17) * (y - 17)) / 12);
  return B;
}

/// A 151 x 151 map of 0.3 m cells, (0, 0) to (45, 45) m: room for the wide window (+-10 m,
/// +-21 deg) around the walk below, so no candidate leaves the map. With `corridors`, only two
/// 3 m wide corridors along the walk hold values (the coverage of a survey: most candidates of a
/// wide window leave it, as on the real floors).
struct SyntheticMap {
  mfm::GridGeometry<double> g;
  std::vector<double> field;
  std::vector<std::uint8_t> valid;
  explicit SyntheticMap(bool corridors = false) {
    g.x0_m = 0;
    g.y0_m = 0;
    g.cell_m = 0.3;
    g.nx = 151;
    g.ny = 151;
    field.resize(static_cast<std::size_t>(3 * g.cell_count()));
    valid.assign(static_cast<std::size_t>(g.cell_count()), 1);
    for (int iy = 0; iy < g.ny; ++iy)
      for (int ix = 0; ix < g.nx; ++ix) {
        const double x = 0.3 * ix, y = 0.3 * iy;
        const Vec3d B = synthetic_field(x, y);
        for (int c = 0; c < 3; ++c) field[static_cast<std::size_t>(3 * g.linear_index(ix, iy) + c)] = B[c];
        const bool east = y >= 14.5 && y <= 17.5 && x >= 8 && x <= 26.5;  // along y = 16
        const bool north = x >= 23.5 && x <= 26.5 && y >= 14.5 && y <= 34;  // along x = 25
        if (corridors && !east && !north) valid[static_cast<std::size_t>(g.linear_index(ix, iy))] = 0;
      }
  }
  mfm::GridMapView<double> view() const { return mfm::GridMapView<double>(g, field.data(), valid.data()); }
};

using Profile = mfm::MagProfileBuffer<double, 0, mfm::match::kProfileCapacity>;
using Matcher = mfm::MagMatcher<double, mfm::match::kProfileCapacity>;

/// The observed profile of a 14.5 m walk (6 m east, a quarter circle of 3 m radius to the left,
/// then north) at 100 Hz, 1.2 m/s, phone pitched 50 deg with a swaying roll; the PDR's trajectory
/// is off the true one by (1.05, -0.75) m and 5.5 deg; a body-frame bias of tens of uT and
/// 0.3 uT noise. The 13 m window holds 44 points.
std::unique_ptr<Profile> synthetic_profile() {
  const Vec2d start(16.0, 16.0), dr(1.05, -0.75);
  const double dtheta = 5.5 * kDeg, length_m = 14.5;
  const Vec3d bias_b(30.0, -25.0, 18.0);
  const Eigen::Matrix2d R_inv = rot_z(-dtheta).topLeftCorner<2, 2>();
  auto buf = std::make_unique<Profile>();
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int k = 0;; ++k) {
    const double t = 0.01 * k;
    const double s = 1.2 * t + 0.02 * std::sin(2 * kPiD * 1.8 * t);
    if (s > length_m) break;
    const double l1 = 6.0, rad = 3.0, l2 = 0.5 * kPiD * rad;
    Vec2d p;
    double yaw = 0;
    if (s < l1) {
      p = start + Vec2d(s, 0);
    } else if (s < l1 + l2) {
      const double a = (s - l1) / rad;
      p = start + Vec2d(l1 + rad * std::sin(a), rad * (1 - std::cos(a)));
      yaw = a;
    } else {
      p = start + Vec2d(l1 + rad, rad + (s - l1 - l2));
      yaw = 0.5 * kPiD;
    }
    const Mat3d C_true = rot_z(yaw - 0.5 * kPiD) * rot_x(50 * kDeg) * rot_y(3 * kDeg * std::sin(2 * kPiD * 0.9 * t));
    const Vec3d m = C_true.transpose() * synthetic_field(p.x(), p.y()) + bias_b + Vec3d(noise(rng), noise(rng), noise(rng));
    const Vec2d p_pdr = R_inv * (p - start - dr) + start;
    buf->push(t, p_pdr, rot_z(-dtheta) * C_true, m);
  }
  return buf;
}

/// One complete matching update as run_mfm makes it: prepare (profile copy, candidate grid),
/// the candidate search on a pool of `threads` threads (workspaces kept across updates, as run_mfm does), finish
/// (Gauss-Newton, noise).
/// `kernel`: 0 a map lookup per point and candidate (MatchParams::cell_aligned off: the search as it
/// was), 1 cell-aligned scoring, 2 cell-aligned with the prefilter (the default).
void match_update(benchmark::State& state, double sigma_xy_m, double heading_sigma_rad, int threads,
                  bool corridors = false, int kernel = 2) {
  const SyntheticMap map(corridors);
  const auto profile = synthetic_profile();
  if (!profile->full() || profile->point_count() != 44)
    return state.SkipWithError("the synthetic profile does not hold 44 points");
  auto matcher = std::make_unique<Matcher>();
  auto ws = std::make_unique<std::array<Matcher::Workspace, 8>>();
  mfm::match::ThreadPool pool(threads);  // made once, as run_mfm makes it
  const Eigen::Matrix2d P = Eigen::Matrix2d::Identity() * (sigma_xy_m * sigma_xy_m);
  mfm::MatchParams<double> params;
  params.cell_aligned = kernel >= 1;
  params.prefilter = kernel >= 2;
  if (corridors) params.min_valid_fraction = 0.5;  // mfm_locate --min-valid 0.5, as on the real floors
  mfm::MatchResult<double> r;
  for (auto _ : state) {
    if (matcher->prepare(map.view(), *profile, P, heading_sigma_rad, params) != mfm::MatchStatus::Ok)
      return state.SkipWithError("prepare() failed");
    const mfm::MatchSearchResult<double> s = mfm::search_candidates(*matcher, &pool, *ws);
    r = matcher->finish(s, (*ws)[0]);
    benchmark::DoNotOptimize(r);
  }
  if (r.status != mfm::MatchStatus::Ok) return state.SkipWithError("the match did not give an Ok fix");
  state.SetItemsProcessed(state.iterations() * r.candidate_count);
  state.counters["candidates"] = benchmark::Counter(r.candidate_count);
  state.counters["skipped"] = benchmark::Counter(r.candidates_skipped);
  state.counters["abandoned"] = benchmark::Counter(r.candidates_abandoned);
  state.counters["hw_m"] = benchmark::Counter(r.translation_halfwidth_m);
  state.counters["hw_deg"] = benchmark::Counter(r.rotation_halfwidth_rad / kDeg);
}

/// Default window: sigma 1 m, heading sigma 4 deg: +-3 m, +-12 deg, 21 x 21 x 25 = 11025 candidates.
void BM_MatchUpdate(benchmark::State& state) { match_update(state, 1.0, 4 * kDeg, static_cast<int>(state.range(0))); }
BENCHMARK(BM_MatchUpdate)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

/// Wide window: sigma 3.3 m, heading sigma 7 deg: +-9.9 m (the 10 m clamp), +-21 deg, 67 x 67 x 43
/// candidates (the rotation clamp, 40 deg, would double them; the map below has room for +-21 deg).
/// kernel as in match_update(): here nothing leaves the map, so 2 against 1 is the prefilter's overhead.
void BM_MatchUpdateWide(benchmark::State& state) {
  match_update(state, 3.3, 7 * kDeg, 1, false, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_MatchUpdateWide)->ArgName("kernel")->Arg(0)->Arg(1)->Arg(2)->UseRealTime()->MinTime(2.0)->Unit(benchmark::kMillisecond);

/// The wide window on the corridor map, where most candidates leave the valid cells (as on the
/// real floors): the three kernels of match_update() in one run (the same best candidate).
void BM_MatchUpdateCorridors(benchmark::State& state) {
  match_update(state, 3.3, 7 * kDeg, 1, true, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_MatchUpdateCorridors)->ArgName("kernel")->Arg(0)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

/// One profile point of the particle filter (particle_filter.hpp) with state.range(0) particles
/// over the corridor map, fed the synthetic profile's points in turn (its odometry steps).
void BM_ParticlePoint(benchmark::State& state) {
  using Filter = mfm::MagParticleFilter<double, 16384>;
  const SyntheticMap map(true);
  const auto profile = synthetic_profile();
  mfm::ParticleParams<double> pp;
  pp.particles = static_cast<int>(state.range(0));
  pp.tracking_particles = pp.particles;
  auto f = std::make_unique<Filter>(pp, map.view(), Vec2d(16.0, 16.0), 3.0, mfm::kPi<double>);
  if (!f->is_valid()) return state.SkipWithError(f->invalid_reason());
  int i = 1;
  for (auto _ : state) {
    const auto& q = profile->point(i), &q0 = profile->point(i - 1);
    benchmark::DoNotOptimize(f->update(q.p_xy_m - q0.p_xy_m, q.C_b_n, q.m_b_uT));
    i = i + 1 < profile->point_count() ? i + 1 : 1;
  }
  state.SetItemsProcessed(state.iterations() * f->size());
}
BENCHMARK(BM_ParticlePoint)->ArgName("particles")->Arg(4096)->Arg(16384)->UseRealTime()->Unit(benchmark::kMillisecond);

// ---------------------------------------------------------------------------------------------
// The DTW kernel on the matcher's own pairs

/// The differential observed profile of the synthetic walk against the differential reference
/// profiles of 64 candidates spread over the wide window: the pairs the search compares (43 x 43,
/// the matcher's band ceil(0.15 n) = 7), and an abandon threshold that about 95 % of them exceed
/// (in a search the threshold is the running second-best score, so most pairs are abandoned).
struct DtwPairs {
  std::vector<Vec3d> obs;
  std::vector<std::vector<Vec3d>> refs;
  int band = 0;
  double threshold = 0;
  double cells = 0;  ///< DTW cells inside the band, summed over the pairs
};

const DtwPairs& dtw_pairs() {
  static const DtwPairs p = [] {
    DtwPairs d;
    const SyntheticMap map;
    const auto profile = synthetic_profile();
    auto m = std::make_unique<Matcher>();
    const mfm::MatchParams<double> params;
    m->prepare(map.view(), *profile, Eigen::Matrix2d::Identity() * (3.3 * 3.3), 7 * kDeg, params);
    const int k = m->point_count();
    std::vector<Vec3d> raw(static_cast<std::size_t>(k)), diff(static_cast<std::size_t>(k));
    for (int j = 0; j < k; ++j) raw[static_cast<std::size_t>(j)] = profile->point(j).m_b_uT;
    const int n = Matcher::differential(params.differential, raw.data(), k, diff.data());
    d.obs.assign(diff.begin(), diff.begin() + n);
    for (int c = 0; c < 64; ++c) {
      const int index = static_cast<int>(static_cast<long>(m->candidate_count()) * c / 64);
      bool ok = true;
      for (int j = 0; j < k && ok; ++j)
        ok = m->reference_field_b(m->candidate_xi(index), j, &raw[static_cast<std::size_t>(j)]) == mfm::MapLookupStatus::Ok;
      if (!ok) continue;
      Matcher::differential(params.differential, raw.data(), k, diff.data());
      d.refs.emplace_back(diff.begin(), diff.begin() + n);
    }
    d.band = static_cast<int>(std::ceil(params.dtw_band_fraction * n));
    auto ws = std::make_unique<mfm::DtwWorkspace<double, mfm::match::kProfileCapacity>>();
    std::vector<double> costs;
    for (const auto& r : d.refs) costs.push_back(mfm::dtw(d.obs.data(), n, r.data(), n, d.band, *ws).cost);
    std::sort(costs.begin(), costs.end());
    d.threshold = costs[costs.size() / 20];
    for (int i = 1; i <= n; ++i) d.cells += std::min(n, i + d.band) - std::max(1, i - d.band) + 1;
    d.cells *= static_cast<double>(d.refs.size());
    return d;
  }();
  return p;
}

/// kernel 0: the single pass with path lengths (detail::dtw_full); 1: mfm::dtw (the costs alone
/// first, the full pass for the pairs that survive); 2: mfm::dtw_lanes, kMatchLanes pairs at once
/// (the matcher's search). threshold 0: none; 1: the 5 % quantile.
void BM_Dtw(benchmark::State& state) {
  const DtwPairs& p = dtw_pairs();
  if (p.refs.size() != 64) return state.SkipWithError("a candidate of the DTW pairs left the map");
  auto ws = std::make_unique<mfm::DtwWorkspace<double, mfm::match::kProfileCapacity>>();
  const int n = static_cast<int>(p.obs.size());
  const double thr = state.range(1) != 0 ? p.threshold : std::numeric_limits<double>::infinity();
  double sum = 0;
  int abandoned = 0;
  constexpr int kLanes = mfm::kMatchLanes;
  auto lanes = std::make_unique<mfm::DtwLanesWorkspace<double, mfm::match::kProfileCapacity, kLanes>>();
  std::array<mfm::DtwResult<double>, kLanes> out;
  for (auto _ : state) {
    abandoned = 0;
    if (state.range(0) == 2) {  // batches of kLanes pairs, as the matcher's search runs them
      for (std::size_t first = 0; first < p.refs.size(); first += kLanes) {
        for (int l = 0; l < kLanes; ++l) lanes->set_lane(l, p.obs.data(), p.refs[first + static_cast<std::size_t>(l)].data(), n, p.band);
        mfm::dtw_lanes(thr, *lanes, out.data());
        for (const auto& d : out) {
          sum += d.path_length;
          abandoned += d.abandoned;
        }
      }
      benchmark::DoNotOptimize(sum);
      continue;
    }
    for (const auto& r : p.refs) {
      const auto d = state.range(0) == 0 ? mfm::detail::dtw_full(p.obs.data(), n, r.data(), n, p.band, *ws, thr)
                                         : mfm::dtw(p.obs.data(), n, r.data(), n, p.band, *ws, thr);
      sum += d.path_length;
      abandoned += d.abandoned;
    }
    benchmark::DoNotOptimize(sum);
  }
  state.counters["abandoned"] = benchmark::Counter(abandoned);
  state.counters["s_per_cell"] =
      benchmark::Counter(p.cells, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Dtw)
    ->ArgNames({"kernel", "threshold"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({0, 1})
    ->Args({1, 1})
    ->Args({2, 1})
    ->UseRealTime();

// ---------------------------------------------------------------------------------------------
// A whole simulated walk

/// A test walk of the default simulated world (seed 5, as tests/lib/test_mfm_run.cpp) and the
/// true field of that world on 0.3 m cells at the walker's phone height; built once.
struct SimWalk {
  mfm::io::Recording rec;
  mfm::map::MagneticMap map;
  mfm::io::PoseSample start;
  double duration_s = 0;
};

const SimWalk& sim_walk() {
  static const SimWalk w = [] {
    constexpr std::uint64_t seed = 5;
    SimWalk c;
    const mfm::sim::World world = mfm::sim::default_world(seed);
    mfm::sim::Rng rng(seed * 11 + 3);
    const mfm::sim::WalkPlan plan = mfm::sim::test_route(world.floor, rng);
    const mfm::sim::WalkerParams walker = mfm::sim::random_walker(rng);
    const mfm::sim::Walk walk(plan, walker, rng);
    mfm::sim::RecordingSpec spec{"test", &mfm::sim::phone_profile("mi8"), false, {}, 0.0};
    c.rec = mfm::sim::simulate_recording(world, walk, spec, rng);
    c.map = mfm::sim::true_field_map(world, 0.3, walker.phone_height_m);
    std::size_t k = 0;
    while (k + 1 < c.rec.truth.size() && c.rec.truth[k].t_s < 4.0) ++k;
    c.start = c.rec.truth[k];
    const double t0 = std::max(c.rec.acc_mps2.front().t_s, c.rec.gyro_radps.front().t_s);
    const double t1 = std::min(c.rec.acc_mps2.back().t_s, c.rec.gyro_radps.back().t_s);
    c.duration_s = t1 - t0;
    return c;
  }();
  return w;
}

/// run_mfm over the whole walk, started from the truth at 4 s (1 m, 5 deg), one search thread.
void BM_LocateWalk(benchmark::State& state, mfm::match::LocateMode mode) {
  const SimWalk& c = sim_walk();
  mfm::match::MfmRunOptions o;
  o.locator.mode = mode;
  o.start.start_time_s = c.start.t_s;
  o.start.start_xy_m = c.start.p_n_m.head<2>();
  o.start.start_sigma_m = 1.0;
  double psi0 = 0;
  if (!mfm::device_heading<double>(c.start.q_b_n.toRotationMatrix(), &psi0))
    return state.SkipWithError("the start heading is undefined");
  o.start.start_heading_rad = psi0;
  o.start.start_heading_sigma_rad = 5.0 * kDeg;
  o.threads = 1;
  mfm::match::MfmRunResult r;
  for (auto _ : state) {
    r = mfm::match::run_mfm(c.rec, c.map, o);
    benchmark::DoNotOptimize(r.track.epochs.data());
  }
  state.counters["walk_s"] = benchmark::Counter(c.duration_s);
  state.counters["realtime_factor"] = benchmark::Counter(c.duration_s, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["attempts"] = benchmark::Counter(double(r.counters.attempts));
  state.counters["fixes"] = benchmark::Counter(double(r.counters.fixes));
  state.counters["cand_per_attempt"] =
      benchmark::Counter(r.counters.attempts > 0 ? double(r.counters.candidates) / double(r.counters.attempts) : 0.0);
}

[[maybe_unused]] benchmark::internal::Benchmark* const kLocatePdr =
    benchmark::RegisterBenchmark("BM_LocateWalk/mode:pdr", BM_LocateWalk, mfm::match::LocateMode::kPdr)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3);
[[maybe_unused]] benchmark::internal::Benchmark* const kLocateAmfm =
    benchmark::RegisterBenchmark("BM_LocateWalk/mode:amfm-pdr", BM_LocateWalk, mfm::match::LocateMode::kAmfmPdr)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
