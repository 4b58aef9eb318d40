#pragma once
/// @file locator.hpp
/// The complete per-sample positioner: the phone PDR (pdr.hpp, Section V-A), the observed profile
/// (mag_profile.hpp, Eq. 17), the candidate search and refinement (matcher.hpp, Eqs. 18-21 and
/// 23-29) and their integration (Section V-C, Eq. 22), in the order a phone delivers its samples.
///
/// Use: construct with the parameters, the map (a non-owning GridMapView; may be empty in the
/// `Pdr` mode) and the start; push accelerometer, gyroscope and magnetometer samples as they come
/// (each stream in time order; the streams may be interleaved in any order, but a magnetometer
/// sample must be pushed before the IMU sample that completes the epoch at or after its time, as a
/// time-ordered merge does); read pose() at any time; drain pop_event() (what each matching
/// attempt did) and pop_epoch() (the pose at the output rate) as often as convenient.
///
/// Per IMU epoch (imu_sync.hpp pairs the accelerometer with the gyroscope):
///   1. the magnetometer samples up to the epoch feed the PDR's rest gyro bias (rest_gyro_bias.hpp);
///   2. the PDR takes the epoch;
///   3. at the first aligned epoch at or after the start time the start is applied: position,
///      heading, and the odometry (Pdr::odometry_xy_m(), which fixes leave untouched) starts;
///   4. in the matching modes the same magnetometer samples (those within kMagPairing_s of the
///      epoch) go into the profile with the PDR's odometry position and attitude; every
///      `match_interval_m` of walking once the profile is full, the profile is anchored at the
///      current output position (turned by the heading the fixes turned) and matched, and the fix
///      goes to the filter by the mode's rule and the policy below (an event is queued);
///   5. at the output rate, the epoch's pose is queued.
///
/// Modes (the paper's four, Section VI-C):
/// - `Pdr`: no matching.
/// - `Mfm`: matching on the PDR's profile, no feedback; the output is the latest fix carried on by
///   the PDR's displacement since (an offset added to the PDR position).
/// - `MfmPdr`: the fix feeds the filter (Eq. 22) with a fixed noise `fixed_sigma_m`.
/// - `AmfmPdr`: the fix feeds the filter with the adaptive noise of Eqs. 23-26 (the matched
///   point's covariance, rotation lever arm included), floored at `min_sigma_m`.
///
/// Policy (not in the paper; docs/matching.md says why and where each rule was chosen):
/// - gate: a fix whose innovation is inconsistent with the filter (normalised innovation squared
///   above `gate_nis`, chi-square 2 dof; with heading feedback also `gate_pose_nis` on the pose,
///   3 dof) is refused; in `Mfm` the same test is made against the output position;
/// - chains: successive unused matches form a chain while each agrees with the previous one
///   carried forward by the output's displacement (within `chain_tolerance_m` and
///   `chain_tolerance_rad`); the first fix of a walk waits for a chain of `confirm_matches`;
/// - window edge: a match whose best candidate lies on the border of the translation window is
///   refused (`refuse_window_edge`): the best inside is then only the window's bound;
/// - widening: after `widen_after` misses in a row (refused at the edge, or every candidate off
///   the map) the search window's sigma is `widen_factor` times the filter's until a window holds
///   a match; such a match must pass the gate and joins no chain;
/// - reseat: when `reseat_after` successive matches of a chain are all refused, the filter's
///   position is the outlier: its covariance is widened to the shift and the latest match is
///   applied without the gate.
///
/// Time is double seconds whatever the Scalar (timestamps counted from boot keep their
/// resolution in a float build).
///
/// Core header: fixed-size storage (the object is large: allocate it once), no allocation,
/// exceptions, I/O or threads on the per-sample path; the candidate search runs on the caller's
/// SearchExecutor (search_executor.hpp) or on the calling thread.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "mfm/frames.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/heading_prior.hpp"
#include "mfm/imu_sync.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/mag_sanity.hpp"
#include "mfm/matcher.hpp"
#include "mfm/pdr.hpp"
#include "mfm/search_executor.hpp"
#include "mfm/types.hpp"

namespace mfm {

/// The positioning modes (Section VI-C).
enum class LocateMode { kPdr, kMfm, kMfmPdr, kAmfmPdr };

template <class Scalar_>
struct LocatorParams {
  using Scalar = Scalar_;
  PdrParams<Scalar> pdr;
  LocateMode mode = LocateMode::kAmfmPdr;
  MagProfileParams<Scalar> profile;  ///< length 13 m (the paper's), bins of 0.3 m
  MatchParams<Scalar> match;
  Scalar match_interval_m = Scalar(2);  ///< walking between matching attempts [m]
  /// > 0: the first attempts come once the profile covers this much walking [m], before it is
  /// full (a HypothesisBank's hypotheses, which weigh many short matches); 0: only a full profile
  /// is matched (the paper's).
  Scalar first_match_m = Scalar(0);
  Scalar fixed_sigma_m = Scalar(1);     ///< MfmPdr: the fixed MFM position noise [m]
  Scalar min_sigma_m = Scalar(0.1);     ///< AmfmPdr: floor of the adaptive noise per axis [m]
  /// AmfmPdr: factor on the Eqs. 23-26 sigma (Eq. 23 takes the profile's residuals as
  /// independent; neighbouring bins and successive profiles are not). 1 is the paper's formula
  /// (docs/matching.md, tuning).
  Scalar adaptive_noise_scale = Scalar(6);
  /// AmfmPdr: the match's rotation also feeds the filter as a heading, jointly with the position
  /// (not in the paper, which feeds the position alone: false).
  bool heading_feedback = true;
  Scalar min_heading_sigma_rad = Scalar(4) * kDegToRad<Scalar>;  ///< floor of the heading fix's sigma
  Scalar gate_nis = Scalar(13.82);       ///< chi-square 2 dof, 99.9 %, on the position; 0: no gate
  Scalar gate_pose_nis = Scalar(16.27);  ///< chi-square 3 dof, 99.9 %, on the pose; 0: position gate alone
  int confirm_matches = 1;   ///< matches in a consistent chain before the first fix (1: at once)
  int reseat_after = 3;      ///< refused matches of a consistent chain that reseat the filter; 0: never
  bool refuse_window_edge = true;  ///< refuse a best candidate on the translation window's border
  int widen_after = 1;             ///< misses in a row before the window widens; 0: never
  Scalar widen_factor = Scalar(2);  ///< factor on the widened window's sigma (>= 1)
  Scalar chain_tolerance_m = Scalar(1);                          ///< position agreement of successive matches [m]
  Scalar chain_tolerance_rad = Scalar(20) * kDegToRad<Scalar>;   ///< rotation agreement of successive matches
  double output_rate_hz = 10.0;  ///< rate of the queued output epochs (at most the IMU rate)
  /// The magnetometer's plausibility (mag_sanity.hpp): while it is dead, stuck or in other units
  /// no match is attempted (MatchState::MagFault), and after it recovers only once the profile
  /// holds none of its faulty samples. False: matched whatever it reads.
  bool check_magnetometer = true;
  MagSanityParams<Scalar> mag_sanity;

  /// The first parameter that is out of range, or nullptr if all are valid.
  const char* invalid_reason() const {
    using std::isfinite;
    if (!profile.is_valid()) return "invalid profile parameters";
    if (!match.is_valid()) return "invalid match parameters";
    if (!(match_interval_m > 0) || !(fixed_sigma_m > 0) || !(min_sigma_m > 0) || !(gate_nis >= 0) ||
        !(adaptive_noise_scale > 0) || !(gate_pose_nis >= 0))
      return "match interval, fixed sigma and min sigma must be > 0, the gates >= 0";
    if (confirm_matches < 1 || reseat_after < 0 || !(chain_tolerance_m > 0) || !(chain_tolerance_rad > 0) ||
        widen_after < 0 || !(widen_factor >= 1) || !isfinite(widen_factor))
      return "confirm_matches must be >= 1, reseat_after and widen_after >= 0, the chain tolerances > 0, "
             "widen_factor >= 1";
    if (!(output_rate_hz > 0) || !isfinite(output_rate_hz)) return "output rate must be positive";
    if (!(first_match_m >= 0) || !isfinite(first_match_m)) return "first_match_m must be >= 0";
    if (!mag_sanity.is_valid()) return "invalid magnetometer plausibility parameters";
    return nullptr;
  }
  bool is_valid() const { return invalid_reason() == nullptr; }
};

/// Where and when the walk starts.
template <class Scalar_>
struct LocatorStart {
  using Scalar = Scalar_;
  /// The start is the first aligned IMU epoch at or after this time [s] (default: the first one).
  double t_s = -std::numeric_limits<double>::infinity();
  Vec2<Scalar> p_xy_m = Vec2<Scalar>::Zero();  ///< x east, y north [m]
  Scalar sigma_m = Scalar(0);                  ///< its standard deviation [m]
  Scalar heading_rad = Scalar(0);              ///< device heading at the start (ENU yaw, frames.hpp) [rad]
  Scalar heading_sigma_rad = kPi<Scalar>;      ///< its standard deviation (pi: unknown)
  /// True: the heading is known from the outset (the user's), so the initial alignment takes it
  /// too. False: the alignment starts from north with sigma pi, and the heading above is applied
  /// at the start time (e.g. the phone's own estimate there).
  bool heading_at_alignment = true;
};

/// What the matching says of an epoch.
enum class MatchState : std::uint8_t {
  None,      ///< no matching (the Pdr mode)
  Waiting,   ///< no fix yet, no attempt at this epoch
  Coasting,  ///< on the PDR since the last fix
  Matched,   ///< a fix was used at this epoch
  Pending,   ///< a match is held back until a chain confirms it
  Rejected,  ///< a match was refused (gate or window edge)
  OffMap,    ///< every candidate left the valid map
  Flat,      ///< the map's gradients did not fix the position
  Failed,    ///< the profile or the update refused the input
  MagFault   ///< no matching: the magnetometer is implausible (dead, stuck, other units; mag_sanity.hpp)
};

/// What was done with a matching attempt whose status is Ok.
enum class MatchDecision : std::uint8_t {
  None,      ///< not an Ok match (see the event's status)
  Fix,       ///< used
  Reseat,    ///< used without the gate after a chain of refusals
  Pending,   ///< held back: the first fix waits for a consistent chain
  Rejected,  ///< refused by the gate
  Edge       ///< refused: the best candidate lay on the window's border
};

/// One matching attempt: the matcher's answer and what the Locator did with it.
template <class Scalar_>
struct LocatorEvent {
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  double t_s = 0;
  /// The matcher's answer as it gave it (status, scores, xi, covariance, candidates, window);
  /// status ProfileTooShort / NoValidCandidate / ... when the attempt stopped before a match.
  MatchResult<Scalar> match;
  MatchDecision decision = MatchDecision::None;
  bool accepted = false;  ///< the fix was used (Fix or Reseat)
  int chain = 0;          ///< length of the consistent chain it ends (1: alone)
  bool at_edge = false;   ///< the best candidate lay on the translation window's border (Ok only)
  bool widened = false;   ///< the window was widened after misses
  Vec2 fix_xy_m = Vec2::Zero();    ///< the matched current position (Ok only)
  Vec2 prior_xy_m = Vec2::Zero();  ///< the output position before the fix
  Mat2 R_xy_m2 = Mat2::Zero();       ///< the noise given to the fix
  Mat2 P_prior_xy_m2 = Mat2::Zero(); ///< the prior's covariance (search window)
  Scalar nis = Scalar(0);       ///< normalised innovation squared (position)
  Scalar nis_pose = Scalar(0);  ///< ... of the pose (heading feedback only)
  Scalar heading_sigma_rad = Scalar(0);   ///< sigma of the heading fix (heading feedback only) [rad]
  Scalar heading_change_rad = Scalar(0);  ///< heading the accepted fix turned in the filter [rad]
  double search_s = 0;  ///< wall time of the search and refinement (0 without a clock) [s]
};

/// One output epoch (and pose()).
/// The largest standard deviation of a horizontal position covariance [m]: the square root of
/// its largest eigenvalue (0 if that is negative), the epochs' sigma_m.
template <class Scalar>
Scalar largest_sigma_m(const Eigen::Matrix<Scalar, 2, 2>& P_xy_m2) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Scalar, 2, 2>> es(P_xy_m2, Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(Scalar(0), es.eigenvalues().maxCoeff()));
}

template <class Scalar_>
struct LocatorEpoch {
  using Scalar = Scalar_;
  double t_s = 0;
  Vec3<Scalar> p_n_m = Vec3<Scalar>::Zero();  ///< the output position (Mfm: the PDR's plus the match offset)
  Scalar heading_rad = Scalar(0);             ///< device heading, ENU yaw [rad] (NaN where undefined)
  Scalar heading_sigma_rad = Scalar(0);
  Scalar sigma_m = Scalar(0);  ///< horizontal position sigma: sqrt of the largest eigenvalue of P_xy [m]
  Eigen::Matrix<Scalar, 2, 2> P_xy_m2 = Eigen::Matrix<Scalar, 2, 2>::Zero();  ///< the filter's
  Scalar step_scale = Scalar(1);
  Mat3<Scalar> C_b_n = Mat3<Scalar>::Identity();  ///< the filter's attitude, body (phone) to n
  PdrMotion motion = PdrMotion::Aligning;
  MatchState match = MatchState::None;
  Scalar match_score = std::numeric_limits<Scalar>::quiet_NaN();  ///< of the latest match (DTW cost) [uT^2]
  Vec2<Scalar> offset_xy_m = Vec2<Scalar>::Zero();  ///< Mfm: the match offset added to the PDR's position
  Scalar walked_m = Scalar(0);  ///< matching modes: walking since the start (the profile's odometry) [m]
  // A HypothesisBank's (hypothesis_bank.hpp) state; a single Locator leaves them as they are.
  int hypotheses = 0;              ///< live hypotheses (0: a single Locator)
  int clusters = 0;                ///< groups of them within the bank's cluster radius
  int hypothesis = -1;             ///< the index of the best, whose pose this is
  Scalar best_weight = Scalar(1);  ///< its share of the weight
  Scalar ess = Scalar(1);          ///< effective number of hypotheses, 1 / sum of squared weights
  bool converged = false;          ///< the best holds the bank's share and the rest lie near it
};

/// Counts of what the matching did.
struct LocatorCounters {
  long attempts = 0;        ///< profiles matched (prepare + search)
  long fixes = 0;           ///< accepted fixes (reseats included)
  long rejected_gate = 0;   ///< matches refused by the gate
  long rejected_edge = 0;   ///< matches refused: best candidate on the window's border
  long pending = 0;         ///< matches held back: the first fix waits for a consistent chain
  long reseats = 0;         ///< refused chains that reseated the filter
  long widened = 0;         ///< attempts searched in a widened window
  long profile_too_short = 0;
  long no_valid_candidate = 0;  ///< every candidate left the valid map
  long not_observable = 0;      ///< the map's gradients do not fix the position
  long other_failures = 0;      ///< prepare/update refused the input
  long candidates = 0;          ///< scored over all attempts
  double search_s = 0;          ///< wall time in the search and refinement (0 without a clock) [s]
  long mag_dropped = 0;         ///< magnetometer samples dropped unmatched (no IMU epoch came for them)
  double mag_fault_s = 0;       ///< time after the start without matching for an implausible magnetometer [s]
  long events_dropped = 0;      ///< events overwritten before pop_event()
  long epochs_dropped = 0;      ///< output epochs overwritten before pop_epoch()
};

/// Fixed-capacity FIFO (the oldest is overwritten when full; push() then returns false).
template <class T, int Capacity>
class RingQueue {
 public:
  static_assert(Capacity > 0, "a ring needs room");
  bool empty() const { return count_ == 0; }
  int size() const { return count_; }
  const T& front() const { return data_[static_cast<std::size_t>(head_)]; }
  const T& at(int i) const { return data_[static_cast<std::size_t>((head_ + i) % Capacity)]; }
  void pop_front() {
    head_ = (head_ + 1) % Capacity;
    --count_;
  }
  bool push_back(const T& v) {
    bool kept = true;
    if (count_ == Capacity) {
      pop_front();
      kept = false;
    }
    data_[static_cast<std::size_t>((head_ + count_) % Capacity)] = v;
    ++count_;
    return kept;
  }

 private:
  std::array<T, Capacity> data_{};
  int head_ = 0, count_ = 0;
};

/// The positioner. ProfileCapacity: profile points the matcher holds (64: 13 m in 0.3 m bins is
/// 44); MaxWorkers: workspaces for the candidate search, so its pieces at most (search_executor.hpp).
template <class Scalar_, int ProfileCapacity = 64, std::size_t MaxWorkers = 8>
class Locator {
 public:
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  using Mat3 = mfm::Mat3<Scalar>;
  using Matcher = MagMatcher<Scalar, ProfileCapacity>;
  using Workspace = MatchWorkspace<Scalar, ProfileCapacity>;
  using Event = LocatorEvent<Scalar>;
  using Epoch = LocatorEpoch<Scalar>;
  static constexpr int kEventCapacity = 16;
  static constexpr int kEpochCapacity = 64;
  static constexpr int kMagCapacity = 512;
  /// A magnetometer sample goes into the profile with an IMU epoch this close after it [s].
  static constexpr double kMagPairing_s = 0.05;

  /// `map` must outlive the locator (may be empty in the Pdr mode). `executor` (may be null: the
  /// calling thread) runs the candidate search. Check is_valid() before use: with invalid
  /// parameters, or a matching mode on a map smaller than 2 x 2 cells, every push is ignored.
  Locator(const LocatorParams<Scalar>& params, const GridMapView<Scalar>& map, const LocatorStart<Scalar>& start,
          SearchExecutor* executor = nullptr)
      : p_(params), map_(map), start_(start), executor_(executor), pdr_(params.pdr), sync_(params.pdr.max_gap_s),
        profile_(params.profile), mag_sanity_(params.mag_sanity) {
    invalid_reason_ = p_.invalid_reason();
    if (!invalid_reason_ && p_.mode != LocateMode::kPdr && (map.geometry().nx < 2 || map.geometry().ny < 2))
      invalid_reason_ = "the map has fewer than 2 x 2 cells";
    pdr_.set_start(Vec3(start.p_xy_m.x(), start.p_xy_m.y(), Scalar(0)),
                   start.heading_at_alignment ? start.heading_rad : Scalar(0),
                   start.heading_at_alignment ? start.heading_sigma_rad : kPi<Scalar>);
  }

  bool is_valid() const { return invalid_reason_ == nullptr; }
  /// Why the locator is not valid (nullptr if it is).
  const char* invalid_reason() const { return invalid_reason_; }
  const LocatorParams<Scalar>& params() const { return p_; }

  /// A wall clock for the search's time in events and counters (seconds, any origin); none: 0.
  void set_clock(double (*now_s)()) { clock_ = now_s; }
  /// Optional: called with every search's input once the matcher is prepared (the anchored
  /// profile points, oldest first, the position covariance and heading sigma that set the
  /// window), before the search; e.g. to record the searches for a replay (bench/). The points
  /// are valid only during the call. nullptr: none.
  using SearchObserver = void (*)(void* context, double t_s, const MagProfilePoint<Scalar>* points, int count,
                                  const Mat2& P_search_xy_m2, Scalar heading_sigma_rad);
  void set_search_observer(SearchObserver observer, void* context) {
    observer_ = observer;
    observer_context_ = context;
  }

  /// Samples, each stream in time order (body frame: m/s^2, rad/s, uT).
  SamplePush push_acc(double t_s, const Vec3& f_b_mps2) {
    if (!is_valid()) return SamplePush::NotFinite;
    const SamplePush s = sync_.push_acc(t_s, f_b_mps2);
    drain_epochs();
    return s;
  }
  SamplePush push_gyro(double t_s, const Vec3& w_b_radps) {
    if (!is_valid()) return SamplePush::NotFinite;
    const SamplePush s = sync_.push_gyro(t_s, w_b_radps);
    drain_epochs();
    return s;
  }
  /// Queued until the IMU epoch at or after its time; then it feeds the rest gyro bias and (in
  /// the matching modes, after the start) the profile.
  /// A sample with a non-finite time, or a time before the previous one, is refused
  /// (NotFinite / NotIncreasing), and so is a time or component beyond its physical limit
  /// (OutOfRange, types.hpp sensor_limits); non-finite field values are refused by the profile
  /// (counted there).
  SamplePush push_mag(double t_s, const Vec3& m_b_uT);

  /// Moves the walk onto another hypothesis of where it is: horizontal position p_xy [m] with
  /// sigma_m, device heading [rad] with heading_sigma_rad, uncorrelated with the rest, and the
  /// matching starts over as before its first fix (no chain, no misses); the profile, kept in the
  /// PDR's odometry frame, stays. For a HypothesisBank's re-spread. False (nothing changed) before
  /// the start or while the heading is undefined.
  bool reseed(const Vec2& p_xy_m, Scalar sigma_m, Scalar heading_rad, Scalar heading_sigma_rad) {
    Scalar psi = Scalar(0);
    if (!started_ || !pdr_.heading_rad(&psi)) return false;
    pdr_.set_position_xy(p_xy_m, sigma_m);
    pdr_.set_heading(heading_rad, heading_sigma_rad);
    have_fix_ = false;
    misses_ = 0;
    chain_length_ = 0;
    offset_xy_m_ = Vec2::Zero();
    return true;
  }

  /// Whether the magnetometer is held off now: judged implausible (mag_sanity.hpp), or recovered
  /// while the profile still holds its samples from before (no attempt is made then; a bank's
  /// particles move but do not weigh).
  bool magnetometer_held() const {
    return p_.check_magnetometer && profile_.walked_length_m() - mag_fault_walked_m_ < p_.profile.length_m;
  }

  /// An external pose observation (a HypothesisBank's particles, hypothesis_bank.hpp): position
  /// p_xy [m] with covariance R_xy [m^2] and device heading [rad] with heading_sigma_rad, one full
  /// update of the filter as the amfm-pdr pose fix (Eq. 22 with the heading), not gated. False
  /// (nothing changed) before the start or if the filter refused it.
  bool apply_pose_observation(const Vec2& p_xy_m, const Mat2& R_xy_m2, Scalar heading_rad, Scalar heading_sigma_rad) {
    if (!started_) return false;
    Mat3 R = Mat3::Zero();
    R.template topLeftCorner<2, 2>() = R_xy_m2;
    R(2, 2) = heading_sigma_rad * heading_sigma_rad;
    if (pdr_.apply_pose_fix(p_xy_m, heading_rad, R).status != EskfStatus::Ok) return false;
    have_fix_ = true;
    return true;
  }

  /// Matches on `map` from the next attempt on (a HypothesisBank's tracking map, of the same grid).
  /// False (nothing changed) if its geometry differs from the current map's.
  bool set_map(const GridMapView<Scalar>& map) {
    if (!map_.geometry().same_grid(map.geometry())) return false;
    map_ = map;
    return true;
  }

  /// Starts the step scale over from the PDR's prior (1, PdrParams::init_scale_sigma): for a
  /// re-spread hypothesis whose scale the fixes of a wrong track had pulled away. False before the
  /// start.
  bool reset_step_scale() {
    if (!started_) return false;
    pdr_.set_step_scale(Scalar(1), pdr_.params().init_scale_sigma);
    return true;
  }

  /// False: the profile is built but no matching attempt is made (a HypothesisBank's scout,
  /// whose profile seeds the bank); true (the default): attempts as the parameters say.
  void set_attempts(bool on) { attempts_on_ = on; }

  /// The profile as the next attempt would match it: its newest ProfileCapacity points (oldest
  /// first) into `out`, anchored at the current output position (`*p_anchor_xy_m`: the PDR's,
  /// plus the Mfm offset) and turned by the heading the fixes turned so far (one rigid rotation:
  /// the matcher's own model). Returns the number of points.
  int anchored_profile(std::array<MagProfilePoint<Scalar>, ProfileCapacity>& out, Vec2* p_anchor_xy_m) const {
    const Vec2 p_out = pdr_.position_n_m().template head<2>() +
                       (p_.mode == LocateMode::kMfm ? offset_xy_m_ : Vec2(Vec2::Zero()));
    const Vec2 p_odo = pdr_.odometry_xy_m();
    const Mat3 R_redo = pdr_.odometry_rotation().transpose();
    const int n = std::min(profile_.point_count(), ProfileCapacity);
    const int first = profile_.point_count() - n;
    for (int i = 0; i < n; ++i) {
      MagProfilePoint<Scalar>& q = out[static_cast<std::size_t>(i)];
      q = profile_.point(first + i);
      q.p_xy_m = R_redo.template topLeftCorner<2, 2>() * (q.p_xy_m - p_odo) + p_out;
      q.C_b_n = R_redo * q.C_b_n;
    }
    *p_anchor_xy_m = p_out;
    return n;
  }

  /// Whether the profile is long enough to be matched: full, or covering first_match_m.
  bool profile_long_enough() const {
    return profile_.full() || (p_.first_match_m > Scalar(0) && profile_.window_length_m() >= p_.first_match_m);
  }

  /// The latest epoch's pose (before the start: not meaningful; see started()).
  Epoch pose() const { return snapshot(last_t_s_, last_motion_, note_); }
  bool started() const { return started_; }
  bool aligned() const { return pdr_.aligned(); }
  double aligned_at_s() const { return aligned_at_s_; }
  double start_time_s() const { return start_time_s_; }
  const Pdr<Scalar>& pdr() const { return pdr_; }
  const LocatorCounters& counters() const { return counters_; }
  const ImuSyncCounters& sync_counters() const { return sync_.counters(); }
  const MagProfileBuffer<Scalar, 0, ProfileCapacity>& profile() const { return profile_; }
  /// The magnetometer's plausibility as judged so far.
  const MagSanity<Scalar>& mag_sanity() const { return mag_sanity_; }

  /// The next matching event, oldest first; false if none.
  bool pop_event(Event* e) {
    if (events_.empty()) return false;
    *e = events_.front();
    events_.pop_front();
    return true;
  }
  /// The next output epoch (at output_rate_hz from the start), oldest first; false if none.
  bool pop_epoch(Epoch* e) {
    if (epochs_.empty()) return false;
    *e = epochs_.front();
    epochs_.pop_front();
    return true;
  }

 private:
  struct MagSample {
    double t_s = 0;
    Vec3 m_b_uT = Vec3::Zero();
  };
  /// The matching's note of the current epoch.
  struct Note {
    MatchState match = MatchState::None;
    Scalar match_score = std::numeric_limits<Scalar>::quiet_NaN();
    Vec2 offset_xy_m = Vec2::Zero();  ///< Mfm: output - PDR
    bool event = false;               ///< an attempt at this epoch: it reaches the next output epoch
  };

  void drain_epochs() {
    ImuEpoch<Scalar> e;
    while (sync_.pop(&e)) on_epoch(e);
  }

  void on_epoch(const ImuEpoch<Scalar>& e);

  /// Drops queued magnetometer samples already given to the rest bias that no later epoch can
  /// pair with the profile (older than kMagPairing_s before t).
  void drop_old_mag(double t) {
    while (mag_rest_ > 0 && mag_.front().t_s < t - kMagPairing_s) {
      mag_.pop_front();
      --mag_rest_;
    }
  }

  Epoch snapshot(double t, PdrMotion motion, const Note& note) const;

  /// The matching at one epoch after the start: the profile, and an attempt when due.
  void match_epoch(double t);

  /// `P` with its eigenvalues raised to at least floor_m2.
  static Mat2 floor_covariance(const Mat2& P, Scalar floor_m2) {
    const Eigen::SelfAdjointEigenSolver<Mat2> es(Scalar(0.5) * (P + P.transpose()));
    const Vec2 l = es.eigenvalues().cwiseMax(floor_m2);
    return es.eigenvectors() * l.asDiagonal() * es.eigenvectors().transpose();
  }

  /// Covariance of the matched pose [x, y, psi] from the match's P_xi: J P_xi J^T with
  /// J = d(r_fix, psi_fix)/d(dx, dy, dtheta, ds), scaled by noise_scale^2; the position block
  /// floored at min_sigma_m per axis and the heading at min_heading_sigma_rad (Eqs. 23-26, 29).
  Mat3 pose_covariance(const Eigen::Matrix<Scalar, match::kXiDim, match::kXiDim>& P_xi,
                       const Eigen::Matrix<Scalar, 2, match::kXiDim>& dr_dxi) const;

  void attempt(double t, const Vec2& p_now);

  /// What becomes of the match in `ev` (its result, prior and window as attempt() filled them in):
  /// the gate, the chain, the window edge, the reseat, the fix.
  void decide(Event& ev, const Vec2& p_now);

  void reject(Event& ev, bool at_edge) {
    ++(at_edge ? counters_.rejected_edge : counters_.rejected_gate);
    if (at_edge) ++misses_;
    ev.decision = at_edge ? MatchDecision::Edge : MatchDecision::Rejected;
    note_.match = MatchState::Rejected;
  }

  /// Whether a match (fix r_fix, xi, at output position p_out) agrees with the chain's latest: that
  /// fix carried by the output's displacement since, turned and scaled by its xi (a rigid
  /// transform of the walk, as the matcher's candidates).
  bool continues_chain(const Vec2& r_fix, const Eigen::Matrix<Scalar, match::kXiDim, 1>& xi, const Vec2& p_out) const {
    using std::abs;
    const Eigen::Matrix<Scalar, 2, 2> Rot = rotation_about_up(chain_xi_[match::kDtheta]).template topLeftCorner<2, 2>();
    const Vec2 predicted = chain_fix_xy_m_ + (Scalar(1) + chain_xi_[match::kDs]) * (Rot * (p_out - chain_prior_xy_m_));
    return (r_fix - predicted).norm() <= p_.chain_tolerance_m &&
           abs(wrap_pi(xi[match::kDtheta] - chain_xi_[match::kDtheta])) <= p_.chain_tolerance_rad;
  }

  LocatorParams<Scalar> p_;
  GridMapView<Scalar> map_;
  LocatorStart<Scalar> start_;
  SearchExecutor* executor_ = nullptr;
  const char* invalid_reason_ = nullptr;
  double (*clock_)() = nullptr;
  SearchObserver observer_ = nullptr;
  void* observer_context_ = nullptr;

  Pdr<Scalar> pdr_;
  ImuSynchronizer<Scalar> sync_;
  MagProfileBuffer<Scalar, 0, ProfileCapacity> profile_;
  MagSanity<Scalar> mag_sanity_;
  /// The profile's walked length when the magnetometer was last judged implausible (-inf: never).
  Scalar mag_fault_walked_m_ = -std::numeric_limits<Scalar>::max();
  /// No attempt before the profile's walked length reaches this (a long IMU gap; -inf: none).
  Scalar no_attempt_before_walked_m_ = -std::numeric_limits<Scalar>::max();
  double prev_epoch_t_s_ = std::numeric_limits<double>::quiet_NaN();
  double epoch_dt_s_ = 0;
  Matcher matcher_;
  LazyWorkspaces<Workspace, MaxWorkers> workspaces_;  // scratch: made when a search first needs it, not copied
  std::array<MagProfilePoint<Scalar>, ProfileCapacity> points_{};
  RingQueue<MagSample, kMagCapacity> mag_;
  bool have_mag_ = false;
  double last_mag_t_s_ = 0;
  int mag_rest_ = 0;  ///< queued magnetometer samples (from the front) already given to the rest bias
  RingQueue<Event, kEventCapacity> events_;
  RingQueue<Epoch, kEpochCapacity> epochs_;
  LocatorCounters counters_;

  bool have_aligned_ = false, started_ = false;
  double aligned_at_s_ = 0, start_time_s_ = 0, last_t_s_ = 0, next_output_t_ = 0;
  PdrMotion last_motion_ = PdrMotion::Aligning;
  Note note_, held_;
  bool have_held_ = false;

  Scalar last_attempt_walked_m_ = -std::numeric_limits<Scalar>::max();
  bool attempts_on_ = true;
  bool have_fix_ = false;
  int misses_ = 0;        ///< successive attempts whose window held no match
  int chain_length_ = 0;  ///< unused matches in a consistent chain
  Vec2 chain_fix_xy_m_ = Vec2::Zero();  ///< the chain's latest: its fix,
  Eigen::Matrix<Scalar, match::kXiDim, 1> chain_xi_ = Eigen::Matrix<Scalar, match::kXiDim, 1>::Zero();  ///< xi,
  Vec2 chain_prior_xy_m_ = Vec2::Zero();  ///< and output position
  Vec2 offset_xy_m_ = Vec2::Zero();       ///< Mfm: output - PDR
  Mat2 R_fix_ = Mat2::Zero();             ///< Mfm: noise of the latest fix
  Mat2 P_pdr_at_fix_ = Mat2::Zero();      ///< Mfm: PDR covariance at the latest fix
};

// ---------------------------------------------------------------------------------------------
// Locator's working members, defined out of the class body: not implicitly inline, so that the
// extern template declarations at the end of this header keep them out of every unit but one
// (docs/architecture.md, "Build").

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
auto Locator<Scalar_, ProfileCapacity, MaxWorkers>::push_mag(double t_s, const Vec3& m_b_uT) -> SamplePush {
  using std::isfinite;
  if (!is_valid() || !isfinite(t_s)) return SamplePush::NotFinite;
  if (!(std::abs(t_s) <= sensor_limits::kTime_s) ||
      (m_b_uT.allFinite() && !(double(m_b_uT.cwiseAbs().maxCoeff()) <= sensor_limits::kMagneticField_uT)))
    return SamplePush::OutOfRange;
  if (have_mag_ && t_s < last_mag_t_s_) return SamplePush::NotIncreasing;
  have_mag_ = true;
  last_mag_t_s_ = t_s;
  SamplePush result = SamplePush::Accepted;
  MagSample s;
  s.t_s = t_s;
  s.m_b_uT = m_b_uT;
  if (mag_.size() == kMagCapacity) {  // no IMU epoch for a long time: the oldest goes to the rest bias only
    if (mag_rest_ == 0) pdr_.push_magnetometer(mag_.front().t_s, mag_.front().m_b_uT);
    else --mag_rest_;
    mag_.pop_front();
    ++counters_.mag_dropped;
    result = SamplePush::Overflow;
  }
  mag_.push_back(s);
  mag_sanity_.push_mag(t_s, m_b_uT);
  return result;
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
void Locator<Scalar_, ProfileCapacity, MaxWorkers>::on_epoch(const ImuEpoch<Scalar>& e) {
  const double t = e.t_s;
  using std::isfinite;
  epoch_dt_s_ = isfinite(prev_epoch_t_s_) && t > prev_epoch_t_s_ ? t - prev_epoch_t_s_ : 0.0;
  if (epoch_dt_s_ < 1.0) mag_sanity_.push_rotation(e.w_b_radps.norm() * static_cast<Scalar>(epoch_dt_s_));
  prev_epoch_t_s_ = t;
  // 1. The magnetometer up to the epoch feeds the rest gyro bias.
  for (; mag_rest_ < mag_.size() && mag_.at(mag_rest_).t_s <= t; ++mag_rest_)
    pdr_.push_magnetometer(mag_.at(mag_rest_).t_s, mag_.at(mag_rest_).m_b_uT);
  // 2. The PDR.
  const PdrEpochResult<Scalar> r = pdr_.push(e);
  if (r.status == PdrStatus::Aligning || r.status == PdrStatus::InvalidInput || !pdr_.aligned()) {
    drop_old_mag(t);
    return;
  }
  // A gap in which the walker may have gone further than the DTW band can absorb (the band's share
  // of the profile's length, at the PDR's gap speed) breaks the profile's geometry: no attempt
  // until the profile holds none of its samples from before the gap.
  if (r.status == PdrStatus::Gap &&
      p_.pdr.gap_velocity_sigma_mps * Scalar(epoch_dt_s_) > p_.match.dtw_band_fraction * p_.profile.length_m)
    no_attempt_before_walked_m_ = profile_.walked_length_m() + p_.profile.length_m;
  // 3. The start.
  if (!started_) {
    if (!have_aligned_) {
      have_aligned_ = true;
      aligned_at_s_ = t;
    }
    if (t < start_.t_s) {
      drop_old_mag(t);
      return;
    }
    pdr_.set_position_xy(start_.p_xy_m, start_.sigma_m);
    pdr_.set_heading(start_.heading_rad, start_.heading_sigma_rad);
    pdr_.reset_odometry();
    started_ = true;
    start_time_s_ = t;
    next_output_t_ = t;
    // Magnetometer samples before the start are not part of the profile.
    drop_old_mag(t);
  }
  last_t_s_ = t;
  last_motion_ = r.motion;
  // 4. The matching.
  if (p_.mode != LocateMode::kPdr) {
    note_.event = false;
    match_epoch(t);
    if (note_.event) {
      held_ = note_;
      have_held_ = true;
    }
  } else {
    drop_old_mag(t);
  }
  // 5. The output.
  if (t + 1e-9 >= next_output_t_) {
    Note out = note_;
    if (have_held_) {  // the event's state and score, with the current offset
      out.match = held_.match;
      out.match_score = held_.match_score;
      have_held_ = false;
    }
    if (!epochs_.push_back(snapshot(t, r.motion, out))) ++counters_.epochs_dropped;
    const double dt = 1.0 / p_.output_rate_hz;
    while (next_output_t_ <= t + 1e-9) next_output_t_ += dt;
  }
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
auto Locator<Scalar_, ProfileCapacity, MaxWorkers>::snapshot(
    double t, PdrMotion motion, const Note& note) const -> Epoch {
  Epoch e;
  e.t_s = t;
  e.p_n_m = pdr_.position_n_m();
  e.p_n_m.template head<2>() += note.offset_xy_m;
  e.offset_xy_m = note.offset_xy_m;
  e.walked_m = profile_.walked_length_m();
  e.match = note.match;
  e.match_score = note.match_score;
  Scalar psi = std::numeric_limits<Scalar>::quiet_NaN(), sig = std::numeric_limits<Scalar>::quiet_NaN();
  pdr_.heading_rad(&psi);
  pdr_.heading_sigma_rad(&sig);
  e.heading_rad = psi;
  e.heading_sigma_rad = sig;
  e.P_xy_m2 = pdr_.position_covariance_xy_m2();
  e.sigma_m = largest_sigma_m(e.P_xy_m2);
  e.step_scale = pdr_.step_scale();
  e.C_b_n = pdr_.filter().nominal.ins.C_b_n;
  e.motion = motion;
  return e;
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
void Locator<Scalar_, ProfileCapacity, MaxWorkers>::match_epoch(double t) {
  const Vec2 p_now = pdr_.position_n_m().template head<2>();
  const Vec2 p_odo = pdr_.odometry_xy_m();
  const Mat3 C_b_odo = pdr_.odometry_C_b_n();
  while (!mag_.empty() && mag_.front().t_s <= t) {
    const MagSample m = mag_.front();
    mag_.pop_front();
    if (mag_rest_ > 0) --mag_rest_;
    if (m.t_s >= t - kMagPairing_s) (void)profile_.push(m.t_s, p_odo, C_b_odo, m.m_b_uT);  // refusals counted there
  }
  // An implausible magnetometer: no attempt until it has recovered and the profile holds none of
  // its samples from before.
  if (p_.check_magnetometer && mag_sanity_.bad()) mag_fault_walked_m_ = profile_.walked_length_m();
  const bool mag_fault = p_.check_magnetometer && profile_.walked_length_m() - mag_fault_walked_m_ < p_.profile.length_m;
  if (mag_fault) {
    note_.match = MatchState::MagFault;
    counters_.mag_fault_s += epoch_dt_s_;
  } else if (attempts_on_ && profile_long_enough() && profile_.walked_length_m() >= no_attempt_before_walked_m_ &&
             profile_.walked_length_m() - last_attempt_walked_m_ >= p_.match_interval_m) {
    last_attempt_walked_m_ = profile_.walked_length_m();
    attempt(t, p_now);
  } else {
    note_.match = have_fix_ ? MatchState::Coasting : MatchState::Waiting;
  }
  if (p_.mode == LocateMode::kMfm) note_.offset_xy_m = offset_xy_m_;
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
auto Locator<Scalar_, ProfileCapacity, MaxWorkers>::pose_covariance(
    const Eigen::Matrix<Scalar, match::kXiDim, match::kXiDim>& P_xi,
    const Eigen::Matrix<Scalar, 2, match::kXiDim>& dr_dxi) const -> Mat3 {
  Eigen::Matrix<Scalar, 3, match::kXiDim> J = Eigen::Matrix<Scalar, 3, match::kXiDim>::Zero();
  J.template topRows<2>() = dr_dxi;
  J(2, match::kDtheta) = 1;
  const Scalar k = p_.adaptive_noise_scale;
  Mat3 R = J * P_xi * J.transpose() * (k * k);
  R = (Scalar(0.5) * (R + R.transpose())).eval();
  R.template topLeftCorner<2, 2>() = floor_covariance(R.template topLeftCorner<2, 2>(), p_.min_sigma_m * p_.min_sigma_m);
  R(2, 2) = std::max(R(2, 2), p_.min_heading_sigma_rad * p_.min_heading_sigma_rad);
  return R;
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
void Locator<Scalar_, ProfileCapacity, MaxWorkers>::attempt(double t, const Vec2& p_now) {
  ++counters_.attempts;
  note_.event = true;
  Event ev;
  ev.t_s = t;
  const double t0 = clock_ ? clock_() : 0.0;
  Vec2 p_out;
  const int n = anchored_profile(points_, &p_out);
  Mat2 P_out = pdr_.position_covariance_xy_m2();
  if (p_.mode == LocateMode::kMfm && have_fix_) P_out = R_fix_ + (P_out - P_pdr_at_fix_);
  P_out = floor_covariance(P_out, Scalar(1e-6));
  Scalar heading_sigma = 0;
  using std::isfinite;
  if (!pdr_.heading_sigma_rad(&heading_sigma) || !isfinite(heading_sigma)) heading_sigma = kPi<Scalar>;

  // After misses the search looks wider than the filter's covariance says (the gate still tests).
  const bool widen = p_.widen_after > 0 && misses_ >= p_.widen_after;
  const Mat2 P_search = widen ? Mat2(P_out * (p_.widen_factor * p_.widen_factor)) : P_out;
  const MatchStatus ps = matcher_.prepare(map_, points_.data(), n, P_search, heading_sigma, p_.match);
  MatchResult<Scalar> r;
  if (ps == MatchStatus::Ok) {
    if (observer_) observer_(observer_context_, t, points_.data(), n, P_search, heading_sigma);
    const MatchSearchResult<Scalar> s = search_candidates(matcher_, executor_, workspaces_);
    r = matcher_.finish(s, workspaces_[0]);
    counters_.candidates += s.evaluated;
  } else {
    r.status = ps;
  }
  if (clock_) {
    ev.search_s = clock_() - t0;
    counters_.search_s += ev.search_s;
  }
  note_.match_score = r.best_score;
  ev.match = r;
  ev.prior_xy_m = p_out;
  ev.P_prior_xy_m2 = P_out;
  ev.at_edge = r.status == MatchStatus::Ok && r.at_translation_edge;
  ev.widened = widen;
  if (widen) ++counters_.widened;
  decide(ev, p_now);
  if (!events_.push_back(ev)) ++counters_.events_dropped;
}

template <class Scalar_, int ProfileCapacity, std::size_t MaxWorkers>
void Locator<Scalar_, ProfileCapacity, MaxWorkers>::decide(Event& ev, const Vec2& p_now) {
  const MatchResult<Scalar>& r = ev.match;
  const bool widen = ev.widened;
  const Vec2& p_out = ev.prior_xy_m;
  const Mat2& P_out = ev.P_prior_xy_m2;
  switch (r.status) {
    case MatchStatus::Ok: break;
    case MatchStatus::ProfileTooShort: ++counters_.profile_too_short; note_.match = MatchState::Failed; return;
    case MatchStatus::NoValidCandidate: ++counters_.no_valid_candidate; ++misses_; note_.match = MatchState::OffMap; return;
    case MatchStatus::NotObservable: ++counters_.not_observable; note_.match = MatchState::Flat; return;
    case MatchStatus::InvalidInput: ++counters_.other_failures; note_.match = MatchState::Failed; return;
  }
  // The fix for now: the refined xi applied to the current (anchored) position (Eq. 18).
  Eigen::Matrix<Scalar, 2, match::kXiDim> dr_dxi;
  const Vec2 r_fix = matcher_.transformed_position_xy_m(r.xi, p_out, &dr_dxi);
  // AmfmPdr: the adaptive noise of Eqs. 23-26 at the current point, with the heading's;
  // otherwise the fixed noise.
  const Mat3 R_pose = pose_covariance(r.P_xi, dr_dxi);
  const Mat2 R = p_.mode == LocateMode::kAmfmPdr ? Mat2(R_pose.template topLeftCorner<2, 2>())
                                                 : Mat2(Mat2::Identity() * (p_.fixed_sigma_m * p_.fixed_sigma_m));
  ev.fix_xy_m = r_fix;
  ev.R_xy_m2 = R;
  if (!R.allFinite() || !r_fix.allFinite()) {
    ++counters_.other_failures;
    note_.match = MatchState::Failed;
    return;
  }
  misses_ = 0;  // the window held a match (unless on its border: below)
  // A widened window's match joins no chain: successive wide searches share most of their
  // profile, and agree with each other on a wrong place as easily as on the right one.
  const bool continues = !widen && chain_length_ > 0 && continues_chain(r_fix, r.xi, p_out);
  chain_length_ = widen ? 0 : continues ? chain_length_ + 1 : 1;
  chain_fix_xy_m_ = r_fix;
  chain_xi_ = r.xi;
  chain_prior_xy_m_ = p_out;
  ev.chain = chain_length_;
  if (!have_fix_ && std::max(chain_length_, 1) < p_.confirm_matches) {
    ++counters_.pending;
    ev.decision = MatchDecision::Pending;
    note_.match = MatchState::Pending;
    return;
  }
  const bool reseat = !widen && p_.reseat_after > 0 && chain_length_ >= p_.reseat_after;
  bool reseated = false;
  const bool at_edge = p_.refuse_window_edge && ev.at_edge;

  if (p_.mode == LocateMode::kMfm) {
    // No feedback: the gate against the output's own prediction, then the output jumps to the fix.
    const Vec2 nu = r_fix - p_out;
    const Mat2 S = P_out + R;
    const Scalar nis = nu.dot(S.ldlt().solve(nu));
    ev.nis = nis;
    if (at_edge || (p_.gate_nis > 0 && !(nis <= p_.gate_nis))) {
      if (!reseat) {
        reject(ev, at_edge);
        return;
      }
      reseated = true;
    }
    offset_xy_m_ += nu;
    R_fix_ = R;
    P_pdr_at_fix_ = pdr_.position_covariance_xy_m2();
  } else {
    Scalar psi_before = 0;
    const bool have_psi = pdr_.heading_rad(&psi_before);
    auto apply = [&](Scalar gate) {
      if (p_.mode == LocateMode::kAmfmPdr && p_.heading_feedback && have_psi) {
        // The match's rotation as a heading observation, jointly with the position (one xi).
        using std::sqrt;
        ev.heading_sigma_rad = sqrt(R_pose(2, 2));
        return pdr_.apply_pose_fix(r_fix, psi_before + r.xi[match::kDtheta], R_pose, gate,
                                   gate > 0 ? p_.gate_pose_nis : Scalar(0), gate > 0 ? &ev.nis_pose : nullptr);
      }
      return pdr_.apply_position_fix(r_fix, R, gate);
    };
    EskfUpdateResult<Scalar> u;
    if (at_edge)
      u.status = EskfStatus::Rejected;
    else
      u = apply(p_.gate_nis);
    ev.nis = u.nis;
    if (u.status == EskfStatus::Rejected && reseat) {
      // The filter's position is the outlier: widened to the shift, then the match applied.
      pdr_.set_position_xy(pdr_.position_n_m().template head<2>(), std::max((r_fix - p_now).norm(), p_.min_sigma_m));
      u = apply(Scalar(0));
      reseated = true;
    } else if (u.status == EskfStatus::Rejected) {
      reject(ev, at_edge);
      return;
    }
    if (u.status != EskfStatus::Ok) {
      ++counters_.other_failures;
      note_.match = MatchState::Failed;
      return;
    }
    Scalar psi_after = 0;
    if (have_psi && pdr_.heading_rad(&psi_after)) ev.heading_change_rad = wrap_pi(psi_after - psi_before);
  }
  if (reseated) ++counters_.reseats;
  ++counters_.fixes;
  ev.accepted = true;
  ev.decision = reseated ? MatchDecision::Reseat : MatchDecision::Fix;
  chain_length_ = 0;  // the chain holds unused matches only
  have_fix_ = true;
  note_.match = MatchState::Matched;
}

// Compiled once in this project's own build (docs/architecture.md, "Build").
#ifdef MFM_EXTERN_TEMPLATES
extern template class Locator<float>;
extern template class Locator<double>;
#endif

}  // namespace mfm
