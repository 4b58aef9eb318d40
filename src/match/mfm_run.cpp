#include "mfm/match/mfm_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "mfm/match/thread_pool.hpp"

namespace mfm::match {

namespace {

struct ModeName {
  LocateMode mode;
  const char* name;
};
constexpr ModeName kModeNames[] = {
    {LocateMode::kPdr, "pdr"}, {LocateMode::kMfm, "mfm"}, {LocateMode::kMfmPdr, "mfm-pdr"}, {LocateMode::kAmfmPdr, "amfm-pdr"}};

// Walking speed that bounds how far the walker gets between a Wi-Fi scan and the start [m/s].
constexpr double kWifiWalkSpeedMps = 1.5;

double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

std::string locate_mode_name(LocateMode mode) {
  for (const ModeName& m : kModeNames)
    if (m.mode == mode) return m.name;
  throw std::invalid_argument("locate mode: unknown enum value");
}

LocateMode parse_locate_mode(const std::string& name) {
  std::string known;
  for (const ModeName& m : kModeNames) {
    if (name == m.name) return m.mode;
    known += known.empty() ? m.name : std::string(", ") + m.name;
  }
  throw std::invalid_argument("unknown mode '" + name + "' (known: " + known + ")");
}

namespace {

/// A position observation for the bank (the Wi-Fi fixes after the start's).
struct PositionObservation {
  double t_s;
  Eigen::Vector2d p_xy_m;
  double sigma_m;
};

/// The recording's streams merged in time order into `loc` (a RunLocator or a RunBank), as a phone
/// delivers them (at equal times: magnetometer, accelerometer, gyroscope, so that an epoch finds
/// the magnetometer samples up to its time), and a bank's position observations at their times;
/// epochs and events collected.
template <class Loc, class Event>
void push_recording(const io::Recording& rec, Loc& loc, std::vector<LocatorEpoch<double>>* epochs,
                    std::vector<Event>* events, const std::vector<PositionObservation>& observations = {}) {
  const auto& acc = rec.acc_mps2;
  const auto& gyro = rec.gyro_radps;
  const auto& mag = rec.mag_uT;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::size_t ia = 0, ig = 0, im = 0, io = 0;
  LocatorEpoch<double> epoch;
  Event event;
  while (ia < acc.size() || ig < gyro.size()) {
    const double ta = ia < acc.size() ? acc[ia].t_s : kInf;
    const double tg = ig < gyro.size() ? gyro[ig].t_s : kInf;
    const double tm = im < mag.size() ? mag[im].t_s : kInf;
    if constexpr (std::is_same_v<Loc, RunBank>) {
      // An observation holds from its time on: pushed once the samples before it are in.
      if (io < observations.size() && observations[io].t_s <= std::min({ta, tg, tm})) {
        loc.push_position_observation(observations[io].p_xy_m, observations[io].sigma_m);
        ++io;
        continue;
      }
    }
    if (tm <= ta && tm <= tg) {
      loc.push_mag(tm, mag[im].v);
      ++im;
      continue;
    }
    if (ta <= tg) {
      loc.push_acc(ta, acc[ia].v);
      ++ia;
    } else {
      loc.push_gyro(tg, gyro[ig].v);
      ++ig;
    }
    while (loc.pop_epoch(&epoch)) epochs->push_back(epoch);
    while (loc.pop_event(&event)) events->push_back(event);
  }
}

void finish_run(const RunLocator& locator, const LocatorStart<double>& start, MfmRunResult* res) {
  if (!locator.aligned()) throw std::invalid_argument("the phone never aligned (no near-still period and too little data)");
  if (!locator.started()) throw std::invalid_argument("no IMU epoch at or after the start time");
  pdr::PdrTrack& track = res->track;
  track.counters = locator.pdr().counters();
  track.sync = locator.sync_counters();
  track.aligned_at_s = locator.aligned_at_s();
  track.start_time_s = locator.start_time_s();
  track.start_heading_rad = start.heading_rad;
  res->counters = locator.counters();
  const MagSanity<double>& ms = locator.mag_sanity();
  res->mag_first_bad = ms.first_bad();
  res->mag_first_bad_s = ms.first_bad_s();
  res->mag_bad_blocks = ms.bad_blocks();
  res->mag_last_median_uT = ms.last_median_uT();
}

}  // namespace

MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap* map, const MfmRunOptions& o) {
  const LocatorParams<double>& p = o.locator;
  if (const char* why = p.invalid_reason()) throw std::invalid_argument(std::string("matching: ") + why);
  const bool matching = p.mode != LocateMode::kPdr;
  if (matching) {
    if (!map) throw std::invalid_argument("matching: no map");
    const GridGeometry<double>& g = map->geometry();
    if (g.nx < 2 || g.ny < 2) throw std::invalid_argument("matching: the map has fewer than 2 x 2 cells");
    if (rec.mag_uT.empty()) throw std::invalid_argument("matching: the recording has no magnetometer samples");
  }
  MfmRunResult res;
  pdr::PdrTrack& track = res.track;
  if (!o.start.position_known && !matching) throw std::invalid_argument("an unknown start position needs a matching mode");
  LocatorStart<double> start = pdr::locator_start(rec, p.pdr, o.start, &track.heading_source);
  std::vector<PositionObservation> wifi_observations;
  const bool wifi = matching && o.wifi && !map->meta.wifi.empty() && !rec.wifi.empty();
  const std::vector<map::WifiScan> scans = wifi ? map::wifi_scans(rec.wifi) : std::vector<map::WifiScan>();
  double observe_after_s = start.t_s;
  if (!o.start.position_known && o.wifi) {
    // The Wi-Fi start: the scan nearest the start time (the first, which then starts the walk).
    if (map->meta.wifi.empty()) res.wifi_none_reason = "the map has no Wi-Fi fingerprints";
    else if (rec.wifi.empty()) res.wifi_none_reason = "the recording has no Wi-Fi scans";
    else {
      if (!std::isfinite(start.t_s)) start.t_s = scans.front().t_s;
      const map::WifiScan* nearest = &scans.front();
      for (const map::WifiScan& s : scans)
        if (std::abs(s.t_s - start.t_s) < std::abs(nearest->t_s - start.t_s)) nearest = &s;
      res.wifi_fix = map::wifi_fix(map->meta.wifi, *nearest, o.wifi_fix);
      res.wifi_scan_t_s = nearest->t_s;
      observe_after_s = std::max(nearest->t_s, start.t_s);
      if (res.wifi_fix) {
        start.p_xy_m = res.wifi_fix->p_n_m;
        start.sigma_m = std::hypot(res.wifi_fix->sigma_m, kWifiWalkSpeedMps * (nearest->t_s - start.t_s));
      } else {
        res.wifi_none_reason = "the scan nearest the start shares too few access points with the map's fingerprints";
      }
    }
  }
  // The later scans' fixes weigh the bank's hypotheses as it walks.
  if (wifi && o.wifi_weighs_hypotheses && !o.start.position_known)
    for (const map::WifiScan& s : scans)
      if (s.t_s > observe_after_s)
        if (const auto f = map::wifi_fix(map->meta.wifi, s, o.wifi_fix)) wifi_observations.push_back({s.t_s, f->p_n_m, f->sigma_m});
  if (!o.start.position_known && !res.wifi_fix) {
    // Anywhere on the map: its centre, with the half-diagonal as sigma (the seeding searches
    // k_sigma of it: every cell).
    const GridGeometry<double>& g = map->geometry();
    const Eigen::Vector2d lo(g.x0_m, g.y0_m), hi = lo + g.cell_m * Eigen::Vector2d(g.nx - 1, g.ny - 1);
    start.p_xy_m = 0.5 * (lo + hi);
    start.sigma_m = 0.5 * (hi - lo).norm();
  }
  if (o.hypotheses < 0) throw std::invalid_argument("hypotheses must be >= 0 (0: auto)");
  // Auto (docs/matching.md, chosen on the three folds): with the caller's heading one Locator;
  // with the phone's orientation estimate as a compass a bank of start headings about it; with
  // no heading a bank seeded by a search around the start. A heading from the magnetometer as
  // recorded holds its hard-iron bias (docs/formats.md: never assumed bias-free; 40-180 deg off
  // on the simulated phones), so it counts as none.
  HypothesisBankParams<double> bank_params = o.bank;
  bank_params.hypotheses = std::max(1, o.hypotheses);
  if (matching && o.hypotheses == 0 && !o.start.start_heading_rad) {
    if (track.heading_source == "orientation") {
      bank_params.hypotheses = HypothesisBankParams<double>().hypotheses;
    } else {
      start.sigma_m = std::max(start.sigma_m, o.bank.seed_above_sigma_m);
      start.heading_sigma_rad = kPi<double>;
    }
  }
  res.start_sigma_m = start.sigma_m;

  std::unique_ptr<ThreadPool> pool;
  if (matching && o.threads != 1) pool = std::make_unique<ThreadPool>(o.threads);
  const GridMapView<double> view = matching ? map->view() : GridMapView<double>();

  if (bank_params.hypotheses > 1 || (matching && start.sigma_m >= o.bank.seed_above_sigma_m)) {
    if (!matching) throw std::invalid_argument("hypotheses: several need a matching mode");
    if (o.record_searches)
      throw std::invalid_argument("searches are recorded with one hypothesis only (with a start heading, or hypotheses 1)");
    auto bank = std::make_unique<RunBank>(p, bank_params, view, start, pool.get());
    if (!bank->is_valid()) throw std::invalid_argument(std::string("hypotheses: ") + bank->invalid_reason());
    bank->set_clock(&steady_now_s);
    if (o.track_map && !bank->set_track_map(o.track_map->view()))
      throw std::invalid_argument("track map: its grid differs from the map's (build both from the same survey and cell size)");
    std::vector<BankEvent<double>> events;
    push_recording(rec, *bank, &track.epochs, &events, wifi_observations);
    res.wifi_observations = bank->observations_used();
    res.hypotheses = bank->seeding() ? bank->seeds_made() : bank_params.hypotheses;
    res.converged_at_s = bank->converged_at_s();
    res.respreads = bank->respreads();
    res.seeded_at_s = bank->seeded_at_s();
    res.seeds = bank->seeds_made();
    res.seed_tiles = bank->seed_tiles();
    res.seed_candidates = bank->seed_candidates();
    res.seed_search_s = bank->seed_search_s();
    res.seed_scan_began_s = bank->seed_scan_began_s();
    const int best = bank->best_index();
    for (const auto& e : events)
      if (e.hypothesis == best) res.events.push_back(e.event);
    finish_run(bank->best(), start, &res);
    return res;
  }

  auto locator = std::make_unique<RunLocator>(p, view, start, pool.get());
  if (!locator->is_valid()) throw std::invalid_argument(std::string("matching: ") + locator->invalid_reason());
  locator->set_clock(&steady_now_s);
  if (o.record_searches)
    locator->set_search_observer(
        [](void* context, double t_s, const MagProfilePoint<double>* points, int count, const Eigen::Matrix2d& P,
           double heading_sigma_rad) {
          io::RecordedSearch s;
          s.t_s = t_s;
          s.P_search_xy_m2 = P;
          s.heading_sigma_rad = heading_sigma_rad;
          s.points.assign(points, points + count);
          static_cast<std::vector<io::RecordedSearch>*>(context)->push_back(std::move(s));
        },
        &res.searches);
  push_recording(rec, *locator, &track.epochs, &res.events);
  finish_run(*locator, start, &res);
  return res;
}

}  // namespace mfm::match
