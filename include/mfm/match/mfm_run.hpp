#pragma once
/// @file match/mfm_run.hpp
/// A whole recording through the core Locator (locator.hpp): what `mfm_locate` runs in each of the
/// paper's four modes (Section VI-C). The recording's accelerometer, gyroscope and magnetometer
/// streams are merged in time order into one Locator, as a phone would push them; its output
/// epochs and matching events are collected. The start (position, time, and the phone's own
/// heading when none is given) comes from pdr/pdr_run.hpp's locator_start(). The candidate search
/// runs on a thread pool made once per run.
///
/// Reads only the phone's own streams (acc, gyro, mag, orientation for the heading prior, and
/// Wi-Fi for a start with no position) and the map; never landmarks, control points, reference
/// poses or truth.

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/io/search_dump.hpp"
#include "mfm/hypothesis_bank.hpp"
#include "mfm/locator.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/pdr/pdr_run.hpp"

namespace mfm::match {

using mfm::LocateMode;
class ThreadPool;

/// "pdr", "mfm", "mfm-pdr", "amfm-pdr".
std::string locate_mode_name(LocateMode mode);
/// Throws std::invalid_argument listing the names.
LocateMode parse_locate_mode(const std::string& name);

/// Profile points the matcher holds: 13 m of walking in 0.3 m bins is 44.
inline constexpr int kProfileCapacity = 64;

/// The Locator the library runs (double, 64 profile points, up to 8 search workers).
using RunLocator = Locator<double, kProfileCapacity, 8>;
using MatchEvent = LocatorEvent<double>;
/// The bank of hypotheses the library runs (RunLocator's hypotheses, up to 24).
using RunBank = HypothesisBank<double, kProfileCapacity, 8, 24, 16384>;
using MfmCounters = LocatorCounters;

struct MfmRunOptions {
  LocatorParams<double> locator;  ///< the PDR, the mode, the matching and its policy, the output rate
  pdr::StartOptions start;        ///< where, when and with which heading the walk starts
  /// How many start hypotheses. 0 (auto, the default; docs/matching.md, chosen on the three
  /// folds): with the caller's heading (start.start_heading_rad) one Locator, the paper's single
  /// hypothesis; otherwise a HypothesisBank seeded around the start, its sigma at least
  /// bank.seed_above_sigma_m: with bank.acquisition Particles (the default) the particle filter,
  /// the phone's orientation estimate weighing its turns as a compass; with Tiles the phone's
  /// heading runs a bank of 12 start headings about it and no heading (none, or the
  /// magnetometer's as recorded: its hard-iron bias is in it) the tile search. 1: one Locator.
  /// N > 1: a bank of N start headings. A start sigma of at least bank.seed_above_sigma_m, or an
  /// unknown position (start.position_known false: the whole map), always runs a seeded bank.
  int hypotheses = 0;
  HypothesisBankParams<double> bank;  ///< the bank's parameters (hypotheses: set from the above)
  /// With a bank: a second map of the same grid matched on while the bank has converged
  /// (HypothesisBank::set_track_map); null: the one map throughout.
  const map::MagneticMap* track_map = nullptr;
  /// An unknown start position (start.position_known false) is first fixed by Wi-Fi when the map
  /// has fingerprints and the recording scans (map/wifi_fingerprints.hpp): the scan nearest the
  /// start time (the first scan, which then is the start time, if none is given), its sigma
  /// widened by walking speed times the time from the scan to the start. Without a fix: the
  /// whole map. The later scans' fixes then weigh the bank's hypotheses
  /// (HypothesisBank::push_position_observation), if wifi_weighs_hypotheses.
  bool wifi = true;
  bool wifi_weighs_hypotheses = true;
  map::WifiFixOptions wifi_fix;
  int threads = 0;                ///< candidate-search threads; 0: the machine's
  bool record_searches = false;   ///< keep every search's input in MfmRunResult::searches
};

struct MfmRunResult {
  pdr::PdrTrack track;
  MfmCounters counters;
  std::vector<MatchEvent> events;  ///< with a bank: those of the hypothesis that is best at the end
  int hypotheses = 1;               ///< hypotheses made at the start
  int respreads = 0;                ///< bank: times the lost best was re-spread
  double converged_at_s = std::numeric_limits<double>::quiet_NaN();  ///< bank: when it first converged
  /// Bank with position seeding (a wide start, HypothesisBank): when the seeds were made (NaN:
  /// never), how many, and the seeding search's tiles and candidates.
  double seeded_at_s = std::numeric_limits<double>::quiet_NaN();
  int seeds = 0;
  long seed_tiles = 0, seed_candidates = 0;
  double seed_search_s = 0;  ///< the seeding search's wall time [s], spread over the pushes ...
  double seed_scan_began_s = std::numeric_limits<double>::quiet_NaN();  ///< ... from this time to seeded_at_s
  /// The particle acquisition (SeedAcquisition::Particles): particles, the valid map cells they
  /// started on, and the walking they took to converge [m] (all they saw if they never did;
  /// 0: no particles); their pose fixes to the filter while tracking.
  int particles = 0;
  long particle_cells = 0;
  double particle_walked_m = 0;
  long particle_fixes = 0;
  double start_sigma_m = 0;  ///< the start's position sigma as run (whole floor: the map's half-diagonal)
  /// The Wi-Fi start (MfmRunOptions::wifi): the fix and its scan's time; why there is none
  /// ("" when there is one, or when the position was given).
  std::optional<map::WifiFix> wifi_fix;
  double wifi_scan_t_s = std::numeric_limits<double>::quiet_NaN();
  std::string wifi_none_reason;
  int wifi_observations = 0;  ///< later scans' fixes that weighed the bank's hypotheses
  /// The magnetometer's plausibility (mag_sanity.hpp): the first implausible verdict and when
  /// (Unknown / NaN: never), blocks judged bad, and the median magnitude of the last block [uT].
  MagVerdict mag_first_bad = MagVerdict::Unknown;
  double mag_first_bad_s = std::numeric_limits<double>::quiet_NaN();
  long mag_bad_blocks = 0;
  double mag_last_median_uT = std::numeric_limits<double>::quiet_NaN();
  std::vector<io::RecordedSearch> searches;  ///< with MfmRunOptions::record_searches
};

/// Where a start's heading comes from; run_mfm's auto rule (MfmRunOptions::hypotheses 0) picks
/// the positioner by it.
enum class StartHeading {
  Caller,   ///< a heading the caller trusts (to its sigma): one Locator, the paper's start
  Compass,  ///< the phone's own heading estimate (orientation): a bank of start headings about it
  None      ///< no heading: a bank seeded by a search around the start
};

/// The streaming positioner that run_mfm pushes a recording through and the C API (mfm.h) wraps:
/// one RunLocator, or a RunBank where the start is uncertain, picked by the rule of
/// MfmRunOptions::hypotheses from the start as given. The start's position must be resolved
/// (given, or a Wi-Fi fix) unless `position_known` is false and it has no fix: then it is the
/// whole map. Samples and position observations are pushed in time order across the streams;
/// epochs and events are popped as they come. Holds `map` (and options.track_map) by pointer:
/// they outlive it.
class Positioner {
 public:
  /// Throws std::invalid_argument as run_mfm on bad options or an unusable map.
  Positioner(const map::MagneticMap* map, const MfmRunOptions& options, const LocatorStart<double>& start,
             StartHeading heading, bool position_known);
  ~Positioner();
  Positioner(const Positioner&) = delete;
  Positioner& operator=(const Positioner&) = delete;

  SamplePush push_acc(double t_s, const Eigen::Vector3d& f_b_mps2);
  SamplePush push_gyro(double t_s, const Eigen::Vector3d& w_b_radps);
  SamplePush push_mag(double t_s, const Eigen::Vector3d& m_b_uT);
  /// A position observation (a Wi-Fi fix): weighs a bank's hypotheses; false (unused) with one Locator.
  bool push_position_observation(const Eigen::Vector2d& p_xy_m, double sigma_m);
  bool pop_epoch(LocatorEpoch<double>* epoch);
  /// An event and the hypothesis it belongs to (0 with one Locator).
  bool pop_event(MatchEvent* event, int* hypothesis);

  bool is_bank() const { return bank_ != nullptr; }
  const RunBank* bank() const { return bank_.get(); }
  /// The Locator: the one, or the bank's best hypothesis.
  const RunLocator& best() const;
  /// The start as run (the whole map's centre and half-diagonal for an unknown position; a
  /// seeded bank's sigma at least bank.seed_above_sigma_m).
  const LocatorStart<double>& start() const { return start_; }
  /// Hypotheses made at the start (a seeded bank: its seeds, once made).
  int hypotheses_made() const;
  /// Every search's input to `observer` (one Locator only: a bank refuses record_searches at construction).
  void set_search_observer(RunLocator::SearchObserver observer, void* context);
  /// Observations pushed to the bank that weighed its hypotheses.
  int observations_used() const;

 private:
  LocatorStart<double> start_;
  int bank_hypotheses_ = 1;
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<RunLocator> locator_;
  std::unique_ptr<RunBank> bank_;
};

/// Runs `rec` through a Locator with `options` against `map` (may be null in the Pdr mode).
/// Throws std::invalid_argument as run_pdr(), and for bad options or a map that cannot be matched
/// (a grid smaller than 2 x 2 cells, no magnetometer samples).
MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap* map, const MfmRunOptions& options);
inline MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap& map, const MfmRunOptions& options) {
  return run_mfm(rec, &map, options);
}

}  // namespace mfm::match
