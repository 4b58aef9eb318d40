#pragma once
/// @file match/mfm_run.hpp
/// Magnetic field matching over a whole recording and its integration with the PDR (paper
/// Sections V-B and V-C): what `mfm_locate --mode mfm|mfm-pdr|amfm-pdr` runs.
///
/// Per IMU epoch (pdr/pdr_run.hpp's hook): the magnetometer samples up to the epoch go into the
/// observed profile (mag_profile.hpp, Eq. 17) with the PDR's attitude and its *relative* position
/// (the PDR's increments, the jumps of position fixes left out, so the profile keeps the walk's
/// shape). Every `match_interval_m` of walking once the profile is full, the profile is anchored
/// at the PDR's current position (its last point moved onto it) and matched (matcher.hpp: the
/// candidate search on `threads` threads, refinement, Eqs. 23-26 noise). The fix is the matched
/// position of the current epoch: the refined xi applied to the current relative position.
///
/// Modes (the paper's four, Section VI-C):
/// - `pdr`: no matching.
/// - `mfm`: matching on the PDR's profile, no feedback; the output is the latest fix carried on by
///   the PDR's displacement since (an offset added to the PDR position).
/// - `mfm-pdr`: the fix feeds the filter (Eq. 22) with a fixed noise `fixed_sigma_m`.
/// - `amfm-pdr`: the fix feeds the filter with the adaptive noise of Eqs. 23-26 (the matched
///   point's covariance, rotation lever arm included), floored at `min_sigma_m`.
/// A fix whose innovation is inconsistent with the PDR (normalised innovation squared above
/// `gate_nis`, chi-square with 2 degrees of freedom) is rejected and counted; in `mfm` the same
/// test is made against the output position. Each output epoch says whether it was matched, is
/// coasting on the PDR since the last fix, or why matching was skipped.
///
/// Confirmation and recovery (not in the paper). Successive matches that were not used form a
/// chain while each agrees with the previous one carried forward by the PDR's displacement (turned
/// and scaled by the earlier match's xi): the later fix within `chain_tolerance_m` of that
/// prediction and the rotations within `chain_tolerance_rad`. The first fix of a walk waits for
/// a chain of `confirm_matches` (a lone match in the wide first window is often a wrong one).
/// A match whose best candidate lies on the border of the translation window is refused
/// (`refuse_window_edge`): the true position may lie outside the window, and the best inside it
/// is then only the window's bound. After `widen_after` such misses in a row (or attempts off the
/// map), the search window is widened by `widen_factor` until a window holds a match; a widened
/// window's match must pass the gate, and joins no chain. When `reseat_after` successive matches
/// in a chain are all refused (by the gate or at the edge), the filter's position is the wrong
/// one, not the matches: its position covariance is widened to the shift and the latest match is
/// applied without the gate (a reseat, counted).
///
/// Reads only the phone's own streams (acc, gyro, mag, and orientation for the heading prior) and
/// the map; never landmarks, control points, reference poses or truth.

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/matcher.hpp"
#include "mfm/pdr/pdr_run.hpp"

namespace mfm::match {

/// The positioning modes of mfm_locate.
enum class LocateMode { kPdr, kMfm, kMfmPdr, kAmfmPdr };

/// "pdr", "mfm", "mfm-pdr", "amfm-pdr".
std::string locate_mode_name(LocateMode mode);
/// Throws std::invalid_argument listing the names.
LocateMode parse_locate_mode(const std::string& name);

/// Profile points the matcher holds: 13 m of walking in 0.3 m bins is 44.
inline constexpr int kProfileCapacity = 64;

struct MfmRunOptions {
  pdr::PdrRunOptions pdr;
  LocateMode mode = LocateMode::kAmfmPdr;
  MagProfileParams<double> profile;  ///< length 13 m (the paper's), bins of 0.3 m
  MatchParams<double> match;
  double match_interval_m = 2.0;     ///< walking between matching attempts [m]
  double fixed_sigma_m = 1.0;        ///< mfm-pdr: the fixed MFM position noise [m]
  double min_sigma_m = 0.1;          ///< amfm-pdr: floor of the adaptive noise per axis [m]
  /// amfm-pdr: the Eqs. 23-26 sigma is multiplied by this (Eq. 23 takes the profile's residuals
  /// as independent, and neighbouring 0.3 m bins are not; successive fixes share most of their
  /// profile). 6 was chosen on the seed-2 simulated scenario, where the fixes' errors were 6-7
  /// times the unscaled sigma (docs/results.md); 1 is the paper's formula.
  double adaptive_noise_scale = 6.0;
  /// amfm-pdr: the match's rotation also feeds the filter as a heading observation, jointly with
  /// the position (covariance from P_xi, scaled as the position); not in the paper, which feeds
  /// the position alone (false).
  bool heading_feedback = true;
  /// Floor of the heading fix's sigma: 4 deg, chosen on IPIN floor 0 (0.5 deg locked route 05 onto
  /// a wrong place; the seed-2 simulation is the same within 3 % at 0.5 and 4 deg).
  double min_heading_sigma_rad = 4 * kPi<double> / 180;
  double gate_nis = 13.82;           ///< chi-square 2 dof, 99.9 %, on the position; 0: no gate
  /// amfm-pdr with heading feedback: also the gate on the whole pose (position and heading with the
  /// filter's correlation between them; chi-square 3 dof, 99.9 %); 0: the position gate alone.
  double gate_pose_nis = 16.27;
  /// Matches in a consistent chain before the first fix; 1: the first match is used at once.
  int confirm_matches = 1;
  /// Gate-refused matches in a consistent chain that reseat the filter on the latest; 0: never.
  int reseat_after = 3;
  /// A match whose best candidate lies on the border of the translation window (the cost may fall
  /// further outside it: MatchResult::at_translation_edge) is refused as by the gate, and counts
  /// towards a reseat. Found on the match logs of IPIN rep 03 (both floors) and checked on the
  /// seed-2 simulation and two other IPIN folds (docs/matching.md, docs/results.md).
  bool refuse_window_edge = true;
  /// After this many successive misses (an attempt off the map, or refused at the window's edge)
  /// the next search window's sigma is `widen_factor` times the filter's, until a window holds a
  /// match; 0: never. Its match must pass the gate: it joins no chain and cannot reseat.
  /// Found and checked as refuse_window_edge: widen_after 1, 2 and 3 were tried on IPIN rep 03
  /// (1 best); widening once or compounding up to 8x gave the same figures.
  int widen_after = 1;
  double widen_factor = 2.0;
  double chain_tolerance_m = 1.0;    ///< position agreement of successive matches [m]
  double chain_tolerance_rad = 20 * kPi<double> / 180;  ///< rotation agreement of successive matches
  int threads = 0;                   ///< candidate-search threads; 0: the machine's
};

/// Counts of what the matching did.
struct MfmCounters {
  long attempts = 0;        ///< profiles matched (prepare + search)
  long fixes = 0;           ///< accepted fixes
  long rejected_gate = 0;   ///< fixes refused by the gate
  long rejected_edge = 0;   ///< matches refused: best candidate on the window's border
  long pending = 0;         ///< matches held back: the first fix waits for a consistent chain
  long reseats = 0;         ///< gate-refused chains that reseated the filter (included in fixes)
  long widened = 0;         ///< attempts searched in a widened window (after misses)
  long profile_too_short = 0;
  long no_valid_candidate = 0;  ///< every candidate left the valid map: skipped, not guessed
  long not_observable = 0;      ///< the map's gradients do not fix the position (flat field)
  long other_failures = 0;      ///< prepare/update refused the input (reported, not used)
  long candidates = 0;          ///< scored over all attempts
  double search_s = 0;          ///< wall time in the candidate search and refinement [s]
};

/// One matching attempt, for logs and for scoring the matches themselves.
struct MatchEvent {
  double t_s = 0;
  MatchStatus status = MatchStatus::InvalidInput;
  bool accepted = false;                              ///< the fix was used (passed the gate, or a reseat)
  /// What was done with an Ok match: "fix", "reseat", "pending" (awaiting confirmation),
  /// "rejected" (the gate) or "edge" (on the window's border); empty for the other statuses.
  const char* decision = "";
  int chain = 0;                                      ///< length of the consistent chain it ends (1: alone)
  bool at_edge = false;  ///< the best candidate lay on the translation window's border (Ok only)
  double window_m = 0;   ///< translation half-width of the search window [m] (0: not prepared)
  bool widened = false;  ///< the window was widened after misses (MfmRunOptions::widen_after)
  Eigen::Vector2d fix_xy_m = Eigen::Vector2d::Zero();  ///< the matched current position (Ok only)
  Eigen::Vector2d prior_xy_m = Eigen::Vector2d::Zero();  ///< the output position before the fix
  Eigen::Matrix2d R_xy_m2 = Eigen::Matrix2d::Zero();   ///< the noise given to the fix
  Eigen::Matrix2d P_prior_xy_m2 = Eigen::Matrix2d::Zero();  ///< the prior's covariance (search window)
  double nis = 0;                                     ///< normalised innovation squared (position)
  double nis_pose = 0;                                ///< ... of the pose (heading feedback only)
  double best_score = 0, second_score = 0;            ///< DTW costs [uT^2]
  double sigma0_uT = 0;
  Eigen::Vector4d xi = Eigen::Vector4d::Zero();       ///< dx, dy [m], dtheta [rad], ds [-]
  double heading_sigma_rad = 0;   ///< sigma of the heading fix (heading feedback only) [rad]
  double heading_change_rad = 0;  ///< heading the accepted fix turned in the filter [rad]
  int candidates = 0;
};

struct MfmRunResult {
  pdr::PdrTrack track;
  MfmCounters counters;
  std::vector<MatchEvent> events;
};

/// Writes the match events as CSV: t_s, status, accepted, fix_x_m, fix_y_m, prior_x_m, prior_y_m,
/// fix_sigma_m (sqrt of the largest eigenvalue of R), prior_sigma_m, nis, best_score, second_score,
/// sigma0_uT, dx_m, dy_m, dtheta_deg, ds, candidates, heading_sigma_deg, heading_change_deg,
/// decision, chain, nis_pose, at_edge, window_m, widened. Atomic; an existing file is an error
/// unless `overwrite`.
void write_match_events_csv(const std::vector<MatchEvent>& events, const std::filesystem::path& path, bool overwrite);

/// "ok", "profile-too-short", "off-map", "flat", "invalid".
const char* match_status_name(MatchStatus s);

/// Runs the PDR over `rec` with the magnetic matching of `options.mode` against `map`. Throws
/// std::invalid_argument as run_pdr(), and for bad options or a map that cannot be matched (a
/// grid smaller than 2 x 2 cells).
MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap& map, const MfmRunOptions& options);

/// The multithreaded candidate search of a prepared matcher: the candidates split into contiguous
/// ranges, one per thread, merged with merge_search_results(); the result does not depend on the
/// thread count. `threads` <= 1 searches on the calling thread. `workspaces` (one per thread,
/// grown as needed, kept by the caller from one update to the next) holds the scratch storage.
MatchSearchResult<double> parallel_search(const MagMatcher<double, kProfileCapacity>& matcher, int threads,
                                          std::vector<MatchWorkspace<double, kProfileCapacity>>* workspaces);

}  // namespace mfm::match
