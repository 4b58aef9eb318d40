#include "mfm/match/mfm_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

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

/// The recording's streams merged in time order into `pos`, as a phone delivers them (at equal
/// times: magnetometer, accelerometer, gyroscope, so that an epoch finds the magnetometer samples
/// up to its time), and a bank's position observations at their times; epochs and events (with
/// their hypothesis) collected.
void push_recording(const io::Recording& rec, Positioner& pos, std::vector<LocatorEpoch<double>>* epochs,
                    std::vector<std::pair<int, MatchEvent>>* events, const std::vector<PositionObservation>& observations) {
  const auto& acc = rec.acc_mps2;
  const auto& gyro = rec.gyro_radps;
  const auto& mag = rec.mag_uT;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::size_t ia = 0, ig = 0, im = 0, io = 0;
  LocatorEpoch<double> epoch;
  MatchEvent event;
  int hypothesis = 0;
  while (ia < acc.size() || ig < gyro.size()) {
    const double ta = ia < acc.size() ? acc[ia].t_s : kInf;
    const double tg = ig < gyro.size() ? gyro[ig].t_s : kInf;
    const double tm = im < mag.size() ? mag[im].t_s : kInf;
    // An observation holds from its time on: pushed once the samples before it are in.
    if (pos.is_bank() && io < observations.size() && observations[io].t_s <= std::min({ta, tg, tm})) {
      pos.push_position_observation(observations[io].p_xy_m, observations[io].sigma_m);
      ++io;
      continue;
    }
    if (tm <= ta && tm <= tg) {
      pos.push_mag(tm, mag[im].v);
      ++im;
      continue;
    }
    if (ta <= tg) {
      pos.push_acc(ta, acc[ia].v);
      ++ia;
    } else {
      pos.push_gyro(tg, gyro[ig].v);
      ++ig;
    }
    while (pos.pop_epoch(&epoch)) epochs->push_back(epoch);
    while (pos.pop_event(&event, &hypothesis)) events->emplace_back(hypothesis, event);
  }
}

/// The checks of run_mfm and Positioner: valid parameters, a matchable map in a matching mode, and
/// a matching mode for an unknown start position. Returns whether the mode matches.
bool check_run_inputs(const LocatorParams<double>& p, const map::MagneticMap* map, bool position_known) {
  if (const char* why = p.invalid_reason()) throw std::invalid_argument(std::string("matching: ") + why);
  const bool matching = p.mode != LocateMode::kPdr;
  if (matching) {
    if (!map) throw std::invalid_argument("matching: no map");
    const GridGeometry<double>& g = map->geometry();
    if (g.nx < 2 || g.ny < 2) throw std::invalid_argument("matching: the map has fewer than 2 x 2 cells");
  }
  if (!position_known && !matching) throw std::invalid_argument("an unknown start position needs a matching mode");
  return matching;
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

Positioner::Positioner(const map::MagneticMap* map, const MfmRunOptions& o, const LocatorStart<double>& start,
                       StartHeading heading, bool position_known)
    : start_(start) {
  const LocatorParams<double>& p = o.locator;
  const bool matching = check_run_inputs(p, map, position_known);
  if (!position_known) {
    // Anywhere on the map: its centre, with the half-diagonal as sigma (the seeding searches
    // k_sigma of it: every cell).
    const GridGeometry<double>& g = map->geometry();
    const Eigen::Vector2d lo(g.x0_m, g.y0_m), hi = lo + g.cell_m * Eigen::Vector2d(g.nx - 1, g.ny - 1);
    start_.p_xy_m = 0.5 * (lo + hi);
    start_.sigma_m = 0.5 * (hi - lo).norm();
  }
  if (o.hypotheses < 0) throw std::invalid_argument("hypotheses must be >= 0 (0: auto)");
  // Auto (docs/matching.md, chosen on the three folds): with the caller's heading one Locator;
  // with the phone's orientation estimate as a compass a bank of start headings about it; with
  // no heading a bank seeded by a search around the start. A heading from the magnetometer as
  // recorded holds its hard-iron bias (docs/formats.md: never assumed bias-free; 40-180 deg off
  // on the simulated phones), so it counts as none.
  HypothesisBankParams<double> bank_params = o.bank;
  bank_params.hypotheses = std::max(1, o.hypotheses);
  if (matching && o.hypotheses == 0 && heading != StartHeading::Caller) {
    // The particle acquisition (the default) seeds every start without the caller's heading,
    // the compass weighing the particles' turns; the tile search seeds only starts without one
    // and leaves the compass to a bank of start headings (docs/matching.md).
    if (heading == StartHeading::Compass && o.bank.acquisition == SeedAcquisition::Tiles) {
      bank_params.hypotheses = HypothesisBankParams<double>().hypotheses;
    } else {
      start_.sigma_m = std::max(start_.sigma_m, o.bank.seed_above_sigma_m);
      if (heading != StartHeading::Compass) start_.heading_sigma_rad = kPi<double>;
    }
  }
  bank_hypotheses_ = bank_params.hypotheses;

  if (matching && o.threads != 1) pool_ = std::make_unique<ThreadPool>(o.threads);
  const GridMapView<double> view = matching ? map->view() : GridMapView<double>();

  if (bank_params.hypotheses > 1 || (matching && start_.sigma_m >= o.bank.seed_above_sigma_m)) {
    if (!matching) throw std::invalid_argument("hypotheses: several need a matching mode");
    if (o.record_searches)
      throw std::invalid_argument("searches are recorded with one hypothesis only (with a start heading, or hypotheses 1)");
    bank_ = std::make_unique<RunBank>(p, bank_params, view, start_, pool_.get());
    if (!bank_->is_valid()) throw std::invalid_argument(std::string("hypotheses: ") + bank_->invalid_reason());
    bank_->set_clock(&steady_now_s);
    if (o.track_map && !bank_->set_track_map(o.track_map->view()))
      throw std::invalid_argument("track map: its grid differs from the map's (build both from the same survey and cell size)");
    return;
  }
  locator_ = std::make_unique<RunLocator>(p, view, start_, pool_.get());
  if (!locator_->is_valid()) throw std::invalid_argument(std::string("matching: ") + locator_->invalid_reason());
  locator_->set_clock(&steady_now_s);
}

Positioner::~Positioner() = default;

SamplePush Positioner::push_acc(double t_s, const Eigen::Vector3d& v) {
  return bank_ ? bank_->push_acc(t_s, v) : locator_->push_acc(t_s, v);
}
SamplePush Positioner::push_gyro(double t_s, const Eigen::Vector3d& v) {
  return bank_ ? bank_->push_gyro(t_s, v) : locator_->push_gyro(t_s, v);
}
SamplePush Positioner::push_mag(double t_s, const Eigen::Vector3d& v) {
  return bank_ ? bank_->push_mag(t_s, v) : locator_->push_mag(t_s, v);
}
bool Positioner::push_position_observation(const Eigen::Vector2d& p_xy_m, double sigma_m) {
  if (!bank_) return false;
  bank_->push_position_observation(p_xy_m, sigma_m);
  return true;
}
bool Positioner::pop_epoch(LocatorEpoch<double>* epoch) {
  return bank_ ? bank_->pop_epoch(epoch) : locator_->pop_epoch(epoch);
}
bool Positioner::pop_event(MatchEvent* event, int* hypothesis) {
  if (!bank_) {
    *hypothesis = 0;
    return locator_->pop_event(event);
  }
  BankEvent<double> e;
  if (!bank_->pop_event(&e)) return false;
  *event = e.event;
  *hypothesis = e.hypothesis;
  return true;
}
const RunLocator& Positioner::best() const { return bank_ ? bank_->best() : *locator_; }
int Positioner::hypotheses_made() const {
  if (!bank_) return 1;
  return bank_->seeding() ? bank_->seeds_made() : bank_hypotheses_;
}
void Positioner::set_search_observer(RunLocator::SearchObserver observer, void* context) {
  if (locator_) locator_->set_search_observer(observer, context);
}
int Positioner::observations_used() const { return bank_ ? bank_->observations_used() : 0; }

MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap* map, const MfmRunOptions& o) {
  const LocatorParams<double>& p = o.locator;
  const bool matching = check_run_inputs(p, map, o.start.position_known);
  if (matching && rec.mag_uT.empty()) throw std::invalid_argument("matching: the recording has no magnetometer samples");
  MfmRunResult res;
  pdr::PdrTrack& track = res.track;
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
  const StartHeading heading = o.start.start_heading_rad          ? StartHeading::Caller
                               : track.heading_source == "orientation" ? StartHeading::Compass
                                                                       : StartHeading::None;
  Positioner pos(map, o, start, heading, o.start.position_known || res.wifi_fix.has_value());
  res.start_sigma_m = pos.start().sigma_m;
  if (o.record_searches)
    pos.set_search_observer(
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
  std::vector<std::pair<int, MatchEvent>> events;
  push_recording(rec, pos, &track.epochs, &events, wifi_observations);
  res.hypotheses = pos.hypotheses_made();
  if (const RunBank* bank = pos.bank()) {
    res.wifi_observations = bank->observations_used();
    res.converged_at_s = bank->converged_at_s();
    res.respreads = bank->respreads();
    res.seeded_at_s = bank->seeded_at_s();
    res.seeds = bank->seeds_made();
    res.seed_tiles = bank->seed_tiles();
    res.seed_candidates = bank->seed_candidates();
    res.seed_search_s = bank->seed_search_s();
    res.seed_scan_began_s = bank->seed_scan_began_s();
    if (const auto* pf = bank->particles()) {
      res.particles = bank->particles_at_acquisition() > 0 ? bank->particles_at_acquisition() : pf->size();
      res.particle_cells = pf->cells();
      res.particle_walked_m = bank->particles_at_acquisition() > 0 ? bank->particle_walk_at_acquisition_m() : pf->walked_m();
      res.particle_fixes = bank->particle_fixes();
    }
  }
  const int best = pos.is_bank() ? pos.bank()->best_index() : 0;
  for (const auto& e : events)
    if (e.first == best) res.events.push_back(e.second);
  finish_run(pos.best(), pos.start(), &res);
  return res;
}

}  // namespace mfm::match
