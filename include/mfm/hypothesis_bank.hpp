#pragma once
/// @file hypothesis_bank.hpp
/// Several hypotheses of the start until the field decides (wave 2, 3/6): a bank of Gaussian
/// hypotheses, each a complete Locator (locator.hpp: its own PDR, profile, search and Eq. 22 fix
/// with the adaptive noise), started at the same position with headings spread over the circle,
/// weighted by the magnetic evidence of their matches against the map. docs/matching.md argues
/// the choice (a bank rather than a particle filter).
///
/// Evidence, in rounds: a round closes when every live hypothesis has made a matching attempt
/// since the previous round (or one has made kRoundAttempts, the others counting as misses).
/// All hypotheses match the same observed profile (the b-frame differential profile of Eq. 19:
/// bias-free, the same magnetometer samples), each in its own window, so their best DTW costs
/// (Eq. 18) are comparable. With the profile's residuals Gaussian of a common unknown variance
/// and nu independent samples, the concentrated likelihood of hypothesis k is ~ cost_k^(-nu/2):
///   log w_k += -(nu / 2) log(cost_k / min_j cost_j),  nu = evidence_dof_per_m * match_interval_m
/// (the profiles of successive attempts overlap; nu counts only the new walking). An attempt
/// that found no candidate on the map, or a hypothesis standing off the map's valid cells, counts
/// as a cost `miss_cost_ratio` times the round's best: the map's coverage as a walkable prior.
/// The compass (the start's heading and its sigma) weights the hypotheses at the start.
///
/// After each round: hypotheses below the best by more than `prune_log_weight` are dropped, and of
/// two within `merge_distance_m` and `merge_heading_rad` the lighter one goes (its weight joins the
/// other). The bank has converged when the best holds `converged_weight` of the weight and every
/// hypothesis of more than 1 % lies within `cluster_radius_m` of it.
///
/// Lost and found: when the converged best has `lost_after` attempts in a row not used as fixes
/// (refused by the gate or at the window's edge, off the map), or its step scale has left
/// 1 +- `lost_scale_deviation` (the PDR's prior is 1 +- 0.1: a walk that the fixes shrink or stretch
/// that far is taken as held to a wrong track), copies of it are spread around it
/// (Locator::reseed: four positions at the re-spread radius and its own, each at -30, 0, +30 deg;
/// a copy of a best whose scale has left that band starts its scale over from the prior; once per
/// lineage) with its weight; the radius starts at `respread_radius_m` and doubles at each re-spread up to
/// `max_respread_radius_m` until the bank has converged to one hypothesis again.
/// With no compass the hypotheses match from `first_match_m` of profile on, before it is full.
///
/// Position seeding (a start whose position sigma is at least `seed_above_sigma_m`: displaced,
/// or anywhere on the map). A scout (one Locator that builds its profile and never matches; with
/// no compass it walks on heading 0 with a compass's sigma, so its PDR runs as with a heading)
/// walks until its profile covers `seed_profile_m`. That profile, which begins at the start, is
/// then searched over the start's area: its first point within k_sigma of the start position,
/// turned over the whole circle (an indoor compass can be off by far more than it claims; it only
/// weighs the seeds), in tiles of
/// +-kSeedTileHalfSteps translation steps and +-kSeedTileHalfRad, each a matcher window of its
/// own (matcher.hpp: the same candidates, DTW and early abandon), seed_work_per_push at a time. A tile's best is a minimum of
/// the cost unless it lies on the tile's border (then it is the slope of one in the next tile);
/// the interior bests are weighted -(nu/2) log(cost) (nu for the profile's length) plus the
/// start's and the compass's Gaussian priors, and kept distinct (two alike within seed_nms_m and
/// seed_nms_rad are one, the heavier). The `seeds` heaviest, within prune_log_weight of the
/// best, become the hypotheses: copies of the scout, Locator::reseed at the seed's current
/// position and heading with seed_sigma_m and seed_heading_sigma_rad, weighted as found. From
/// there the rounds, pruning, merging and lost-and-found above. Until the seeds exist the output
/// is the scout's pose with a compass, else the start position with the walk's displacement in
/// its sigma and no heading (the mean of the start carried along the walk in every heading).
///
/// The particle acquisition (SeedAcquisition::Particles, the default; particle_filter.hpp):
/// instead of the tile search, the scout's profile points feed a particle filter over the
/// start's area and every turn; once it has converged the scout becomes the one hypothesis at
/// its pose. With particle_tracking the particles go on (fed the best hypothesis's points, which
/// its fixes leave untouched), and while they have converged their pose fixes every live
/// hypothesis's filter each particle_fix_interval_m (Locator::apply_pose_observation); the
/// hypotheses then make no DTW attempt unless match_while_particles_track, and the output's
/// converged flag and clusters are the particles'. Position observations weigh the particles.
///
/// Output: the best hypothesis's epoch (attitude, heading, scale, match state) at the weighted
/// mean position of the hypotheses, its covariance widened by their weighted spread (so sigma
/// covers them), the number of hypotheses and clusters, and whether it has converged. Events are those of every hypothesis, tagged with its index.
///
/// Core header: fixed-size storage (large: allocate once), no allocation, exceptions, I/O or
/// threads on the per-sample path.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "mfm/locator.hpp"
#include "mfm/particle_filter.hpp"

namespace mfm {

/// How a seeded start (position sigma >= seed_above_sigma_m) finds where to put its hypotheses.
enum class SeedAcquisition {
  Tiles,     ///< one search of the scout's first profile over the start's area (the file comment)
  Particles  ///< a particle filter along the scout's walk until it converges (particle_filter.hpp)
};

template <class Scalar_>
struct HypothesisBankParams {
  using Scalar = Scalar_;
  int hypotheses = 12;                        ///< start headings spread evenly over the circle
  Scalar evidence_dof_per_m = Scalar(1);      ///< independent profile samples per metre (chosen on fold rep 01)
  Scalar miss_cost_ratio = Scalar(4);         ///< a miss counts as this times the round's best cost
  Scalar prune_log_weight = Scalar(9);        ///< drop hypotheses this far below the best
  Scalar merge_distance_m = Scalar(1.5);      ///< two hypotheses this close (and heading below) are one
  Scalar merge_heading_rad = Scalar(20) * kDegToRad<Scalar>;
  Scalar converged_weight = Scalar(0.9);      ///< the best's share of the weight to converge
  Scalar cluster_radius_m = Scalar(3);        ///< hypotheses within this of another form one cluster
  /// With no compass (heading sigma >= pi), the hypotheses match from this much profile on
  /// (LocatorParams::first_match_m) [m]; 0: only a full profile.
  Scalar first_match_m = Scalar(6);
  /// Lost: the converged best hypothesis has this many attempts in a row not used as fixes
  /// (refused by the gate or at the window's edge, off the map); 0: never.
  int lost_after = 4;
  /// Lost also when the converged best's step scale is farther than this from 1; 0: never.
  Scalar lost_scale_deviation = Scalar(0.3);
  Scalar respread_radius_m = Scalar(4);      ///< first re-spread radius; it doubles while lost
  Scalar max_respread_radius_m = Scalar(32);
  /// Position seeding (see the file comment): a start whose position sigma is at least this is
  /// seeded by a search of the first full profile over the prior [m].
  Scalar seed_above_sigma_m = Scalar(2);
  int seeds = 24;                                        ///< seeds at most (and at most MaxHypotheses)
  Scalar seed_nms_m = Scalar(3);                         ///< two seeds closer than this ...
  Scalar seed_nms_rad = Scalar(25) * kDegToRad<Scalar>;  ///< ... and turned less than this are one
  Scalar seed_sigma_m = Scalar(1);                       ///< a seed's position sigma [m]
  Scalar seed_heading_sigma_rad = Scalar(5) * kDegToRad<Scalar>;  ///< and heading sigma
  /// The scout's profile is searched once it covers this much walking [m] (0: a full profile);
  /// the seeds then match from this much on (LocatorParams::first_match_m).
  Scalar seed_profile_m = Scalar(8);
  /// Work of the seeding search per sample pushed, in candidates scored (each tile counts its
  /// on-map candidates plus kSeedTileWork): the search spreads over the pushes, so no push
  /// stalls (a candidate is ~1.5 us of DTW on this machine, pushes come at ~200-250 Hz: ~0.3 s of
  /// search per second of walk).
  int seed_work_per_push = 1000;
  /// How a seeded start acquires (chosen on the three folds: docs/results.md, 3/6 session 23).
  SeedAcquisition acquisition = SeedAcquisition::Particles;
  ParticleParams<Scalar> particle;  ///< with SeedAcquisition::Particles
  /// With SeedAcquisition::Particles: the particles go on after the acquisition, and while they
  /// have converged their pose is fed to the hypotheses' filter every particle_fix_interval_m of
  /// walking (Locator::apply_pose_observation: Eq. 22 with the heading), its covariance the
  /// particles' spread times particle_fix_sigma_scale squared, floored. False: the acquisition only.
  bool particle_tracking = true;
  Scalar particle_fix_interval_m = Scalar(2);
  Scalar particle_fix_sigma_scale = Scalar(2);
  Scalar particle_fix_min_sigma_m = Scalar(0.3);
  Scalar particle_fix_min_heading_sigma_rad = Scalar(4) * kDegToRad<Scalar>;
  /// While the particles track, the hypotheses also match (their DTW fixes, Eqs. 17-29); false:
  /// the particles' fixes only.
  bool match_while_particles_track = false;

  const char* invalid_reason() const {
    if (!(hypotheses >= 1)) return "hypotheses must be >= 1";
    if (!(evidence_dof_per_m > Scalar(0)) || !std::isfinite(evidence_dof_per_m)) return "evidence_dof_per_m must be > 0";
    if (!(miss_cost_ratio >= Scalar(1)) || !std::isfinite(miss_cost_ratio)) return "miss_cost_ratio must be >= 1";
    if (!(prune_log_weight > Scalar(0)) || !std::isfinite(prune_log_weight)) return "prune_log_weight must be > 0";
    if (!(merge_distance_m >= Scalar(0)) || !(merge_heading_rad >= Scalar(0))) return "merge limits must be >= 0";
    if (!(converged_weight > Scalar(0) && converged_weight <= Scalar(1))) return "converged_weight must be in (0, 1]";
    if (!(cluster_radius_m > Scalar(0)) || !std::isfinite(cluster_radius_m)) return "cluster_radius_m must be > 0";
    if (!(first_match_m >= Scalar(0)) || !std::isfinite(first_match_m)) return "first_match_m must be >= 0";
    if (!(lost_scale_deviation >= Scalar(0)) || !std::isfinite(lost_scale_deviation))
      return "lost_scale_deviation must be >= 0 and finite";
    if (lost_after < 0 || !(respread_radius_m > Scalar(0)) || !(max_respread_radius_m >= respread_radius_m) ||
        !std::isfinite(max_respread_radius_m))
      return "lost_after must be >= 0, 0 < respread_radius_m <= max_respread_radius_m";
    if (!(seed_above_sigma_m > Scalar(0)) || seeds < 1 || !(seed_nms_m >= Scalar(0)) || !(seed_nms_rad >= Scalar(0)) ||
        !(seed_sigma_m > Scalar(0)) || !(seed_heading_sigma_rad > Scalar(0)) || !std::isfinite(seed_sigma_m) ||
        !std::isfinite(seed_heading_sigma_rad) || !(seed_profile_m >= Scalar(0)) || !std::isfinite(seed_profile_m) || seed_work_per_push < 1)
      return "seed_above_sigma_m, seeds, seed_sigma_m and seed_heading_sigma_rad must be > 0, the seed limits >= 0";
    if (acquisition == SeedAcquisition::Particles) return particle.invalid_reason();
    return nullptr;
  }
};

/// One matching attempt of one hypothesis.
template <class Scalar_>
struct BankEvent {
  LocatorEvent<Scalar_> event;
  int hypothesis = -1;
};

template <class Scalar_, int ProfileCapacity = 64, std::size_t MaxWorkers = 8, int MaxHypotheses = 24,
          int MaxParticles = 16384>
class HypothesisBank {
 public:
  using Scalar = Scalar_;
  using Hypothesis = Locator<Scalar, ProfileCapacity, MaxWorkers>;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  using Mat3 = mfm::Mat3<Scalar>;
  using Epoch = LocatorEpoch<Scalar>;
  using Event = BankEvent<Scalar>;
  using ParticleFilter = MagParticleFilter<Scalar, MaxParticles>;
  static constexpr int kMaxHypotheses = MaxHypotheses;
  static constexpr int kMaxParticles = MaxParticles;
  /// A round closes at the latest when one hypothesis has made this many attempts in it.
  static constexpr int kRoundAttempts = 3;
  static constexpr int kEventCapacity = 64;
  static constexpr int kEpochCapacity = 64;

  /// `start`'s heading and heading sigma are the compass prior (sigma >= pi: none). The
  /// hypotheses' headings are start.heading_rad + 2 pi k / n, each with sigma pi / n (at most the
  /// prior's), applied at the start time; those the prior puts below prune_log_weight are not made.
  HypothesisBank(const LocatorParams<Scalar>& params, const HypothesisBankParams<Scalar>& bank,
                 const GridMapView<Scalar>& map, const LocatorStart<Scalar>& start, SearchExecutor* executor = nullptr)
      : bp_(bank), map_(map), start_(start), executor_(executor) {
    invalid_reason_ = bank.invalid_reason();
    if (!invalid_reason_ && bank.hypotheses > MaxHypotheses) invalid_reason_ = "more hypotheses than the bank holds";
    if (!invalid_reason_ && params.mode == LocateMode::kPdr) invalid_reason_ = "the bank needs a matching mode";
    if (!invalid_reason_ && !std::isfinite(start.sigma_m)) invalid_reason_ = "the start's sigma must be finite";
    if (invalid_reason_) return;
    nu_ = bank.evidence_dof_per_m * params.match_interval_m;
    respread_radius_ = bank.respread_radius_m;
    if (start.sigma_m >= bank.seed_above_sigma_m) {
      // A scout builds the first profile; its search over the prior seeds the bank.
      seeding_ = scouting_ = true;
      // Without a compass the scout walks on some heading of moderate sigma: the search turns its
      // profile over the whole circle, and the PDR runs as it does with a heading (an unknown one
      // of sigma pi linearises its updates about an arbitrary heading and bends the odometry).
      LocatorStart<Scalar> scout_start = start;
      if (!(start.heading_sigma_rad < kPi<Scalar>)) {
        scout_start.heading_sigma_rad = kScoutHeadingSigmaRad;
        scout_start.heading_at_alignment = false;
      }
      LocatorParams<Scalar> scout_params = params;
      scout_params.first_match_m = bank.seed_profile_m;
      slot_[0].emplace(scout_params, map, scout_start, executor);
      slot_[0]->set_attempts(false);
      info_[0].live = true;
      count_ = 1;
      if (!slot_[0]->is_valid()) invalid_reason_ = slot_[0]->invalid_reason();
      if (!invalid_reason_ && bank.acquisition == SeedAcquisition::Particles) {
        // The particles' turns are of the scout's frame: about its compass heading, or anywhere.
        pf_.emplace(bank.particle, map, start.p_xy_m, start.sigma_m, start.heading_sigma_rad);
        if (!pf_->is_valid()) invalid_reason_ = pf_->invalid_reason();
      }
      return;
    }
    LocatorParams<Scalar> hypothesis_params = params;
    if (!(start.heading_sigma_rad < kPi<Scalar>)) hypothesis_params.first_match_m = bank.first_match_m;
    const int n = bank.hypotheses;
    const Scalar spacing = Scalar(2) * kPi<Scalar> / Scalar(n);
    const bool prior = start.heading_sigma_rad < kPi<Scalar>;
    for (int k = 0; k < n; ++k) {
      const Scalar offset = wrap_pi(spacing * Scalar(k));
      const Scalar lw = prior ? Scalar(-0.5) * (offset / start.heading_sigma_rad) * (offset / start.heading_sigma_rad)
                              : Scalar(0);
      if (lw < -bank.prune_log_weight) continue;
      LocatorStart<Scalar> s = start;
      s.heading_rad = wrap_pi(start.heading_rad + offset);
      s.heading_sigma_rad = std::min(Scalar(0.5) * spacing, start.heading_sigma_rad);
      s.heading_at_alignment = false;
      slot_[static_cast<std::size_t>(k)].emplace(hypothesis_params, map, s, executor);
      Slot& h = info_[static_cast<std::size_t>(k)];
      h.live = true;
      h.log_weight = lw;
      if (!slot_[static_cast<std::size_t>(k)]->is_valid()) invalid_reason_ = slot_[static_cast<std::size_t>(k)]->invalid_reason();
    }
    count_ = n;
  }

  bool is_valid() const { return invalid_reason_ == nullptr; }
  const char* invalid_reason() const { return invalid_reason_; }

  void set_clock(double (*now_s)()) {
    clock_ = now_s;
    for_each_live([&](Hypothesis& h, int) { h.set_clock(now_s); });
  }

  SamplePush push_acc(double t_s, const Vec3& f_b_mps2) {
    return push_all([&](Hypothesis& h) { return h.push_acc(t_s, f_b_mps2); });
  }
  SamplePush push_gyro(double t_s, const Vec3& w_b_radps) {
    return push_all([&](Hypothesis& h) { return h.push_gyro(t_s, w_b_radps); });
  }
  SamplePush push_mag(double t_s, const Vec3& m_b_uT) {
    return push_all([&](Hypothesis& h) { return h.push_mag(t_s, m_b_uT); });
  }

  /// A coarse absolute position (e.g. a Wi-Fi fix) for now, the latest pushed sample's time, with
  /// its sigma [m]: it weighs the hypotheses by its likelihood and never moves them. Robust: one
  /// observation costs a hypothesis at most kMaxObservationChi2 / 2 against another. While the
  /// scout walks, up to kMaxObservations are kept and weigh the seeds when they are made (each at
  /// where the seed puts the scout's position of the time). Ignored before the start and when
  /// not finite or sigma_m <= 0.
  void push_position_observation(const Vec2& p_xy_m, Scalar sigma_m) {
    if (!is_valid() || !p_xy_m.allFinite() || !(sigma_m > Scalar(0)) || !std::isfinite(sigma_m)) return;
    if (scouting_ && pf_) {
      if (slot_[0]->started() && pf_->observe_position(p_xy_m, sigma_m, kMaxObservationChi2)) ++observations_used_;
      return;
    }
    if (scouting_) {
      if (!slot_[0]->started() || observation_count_ >= kMaxObservations) return;
      observations_[static_cast<std::size_t>(observation_count_++)] =
          Observation{slot_[0]->pose().p_n_m.template head<2>(), p_xy_m, sigma_m};
      return;
    }
    std::array<Scalar, MaxHypotheses> ll{};
    Scalar best = -std::numeric_limits<Scalar>::infinity();
    for_each_live([&](Hypothesis& h, int k) {
      const Epoch e = h.pose();
      ll[static_cast<std::size_t>(k)] = observation_log_likelihood(e.p_n_m.template head<2>(), e.P_xy_m2, p_xy_m, sigma_m);
      best = std::max(best, ll[static_cast<std::size_t>(k)]);
    });
    if (!std::isfinite(best)) return;
    for_each_live([&](Hypothesis&, int k) { info_[static_cast<std::size_t>(k)].log_weight += ll[static_cast<std::size_t>(k)] - best; });
    prune();
    ++observations_used_;
  }
  /// Position observations that weighed the hypotheses (or the seeds).
  int observations_used() const { return observations_used_; }

  bool pop_epoch(Epoch* e) {
    if (epochs_.empty()) return false;
    *e = epochs_.front();
    epochs_.pop_front();
    return true;
  }
  bool pop_event(Event* e) {
    if (events_.empty()) return false;
    *e = events_.front();
    events_.pop_front();
    return true;
  }

  /// The best live hypothesis (its Locator: counters, PDR, start and alignment times).
  const Hypothesis& best() const { return *slot_[static_cast<std::size_t>(best_index())]; }
  int best_index() const {
    int b = -1;
    for (int k = 0; k < count_; ++k)
      if (info_[static_cast<std::size_t>(k)].live && (b < 0 || info_[static_cast<std::size_t>(k)].log_weight >
                                                                   info_[static_cast<std::size_t>(b)].log_weight))
        b = k;
    return b;
  }
  int live_count() const {
    int n = 0;
    for (int k = 0; k < count_; ++k) n += info_[static_cast<std::size_t>(k)].live ? 1 : 0;
    return n;
  }
  int rounds() const { return rounds_; }
  /// A second map of the same grid that the hypotheses match on while the bank has converged (the
  /// first, the constructor's, finds the track: e.g. the paper's cell-mean map to acquire and a
  /// Gaussian-process map of the same survey to track, docs/matching.md); back on the first when
  /// the bank has not converged (a re-spread). False (none set) if the grids differ.
  bool set_track_map(const GridMapView<Scalar>& track) {
    if (!map_.geometry().same_grid(track.geometry())) return false;
    track_map_ = track;
    have_track_map_ = true;
    return true;
  }

  /// Times the lost best was re-spread.
  int respreads() const { return respreads_; }
  /// Time of the first epoch at which the bank had converged (NaN: not yet).
  double converged_at_s() const { return converged_at_s_; }
  /// Position seeding: whether the scout still builds its profile, when the seeds were made
  /// (NaN: not (yet)), how many, and the search's tiles and candidates.
  bool seeding() const { return seeding_; }
  bool scouting() const { return scouting_; }
  double seeded_at_s() const { return seeded_at_s_; }
  /// When the (last) seeding search began: its tiles were scanned from then to seeded_at_s().
  double seed_scan_began_s() const { return seed_scan_began_s_; }
  int seeds_made() const { return seeds_made_; }
  long seed_tiles() const { return seed_tiles_; }
  long seed_candidates() const { return seed_candidates_; }
  /// Wall time of the seeding searches (0 without a clock, set_clock) [s], spread over the pushes
  /// (seed_work_per_push; a search that finds nothing on the map is tried again
  /// match_interval_m later).
  double seed_search_s() const { return seed_search_s_; }
  /// The particle acquisition (SeedAcquisition::Particles), or nullptr.
  const ParticleFilter* particles() const { return pf_ ? &*pf_ : nullptr; }
  /// The particles when they converged (0: not yet) and the walking they had seen [m].
  int particles_at_acquisition() const { return particles_at_acquisition_; }
  Scalar particle_walk_at_acquisition_m() const { return particle_walk_at_acquisition_m_; }
  /// The particles' pose fixes to the hypotheses (particle_tracking).
  long particle_fixes() const { return particle_fixes_; }

 private:
  struct Slot {
    bool live = false;
    Scalar log_weight = Scalar(0);
    int attempts = 0;                                   ///< in the current round
    Scalar cost = std::numeric_limits<Scalar>::quiet_NaN();  ///< latest Ok best cost in the round
    int unused_run = 0;                                 ///< attempts in a row not used as fixes
    bool scale_respread = false;  ///< it, or the best it was copied from, was re-spread for its scale
  };

  /// A tile's best candidate as a seed: its current position and heading, and its log weight
  /// (evidence and prior, up to a constant).
  struct SeedCandidate {
    Vec2 p_xy_m = Vec2::Zero();       ///< the scout's position when frozen, moved by the seed
    Scalar heading_rad = Scalar(0);   ///< and heading
    Vec2 first_xy_m = Vec2::Zero();   ///< the seed: where the profile's first point goes
    Scalar turn_rad = Scalar(0);      ///< and the profile's turn about it
    Scalar log_weight = Scalar(0);
  };
  static constexpr Scalar kScoutHeadingSigmaRad = Scalar(20) * kDegToRad<Scalar>;  ///< a compass's (20 deg)
  /// While the particles acquire, the output has a heading once their turns' spread is below this.
  static constexpr Scalar kParticleHeadingSigmaRad = Scalar(30) * kDegToRad<Scalar>;
  /// Position observations (push_position_observation): the robust cap of one's Mahalanobis
  /// distance squared, and how many the scout keeps for its seeds.
  static constexpr Scalar kMaxObservationChi2 = Scalar(9);
  static constexpr int kMaxObservations = 16;
  struct Observation {
    Vec2 scout_xy_m = Vec2::Zero();  ///< the scout's position at the observation
    Vec2 p_xy_m = Vec2::Zero();
    Scalar sigma_m = Scalar(0);
  };

  /// log N(p - z; 0, P + sigma^2 I), its Mahalanobis term capped at kMaxObservationChi2.
  static Scalar observation_log_likelihood(const Vec2& p, const Mat2& P, const Vec2& z, Scalar sigma_m) {
    const Mat2 S = (P.allFinite() ? P : Mat2::Zero()) + Mat2::Identity() * (sigma_m * sigma_m);
    const Vec2 d = p - z;
    const Scalar m2 = d.dot(S.inverse() * d);
    return Scalar(-0.5) * (std::min(m2, kMaxObservationChi2) + std::log(S.determinant()));
  }
  static constexpr int kSeedKeep = 64;           ///< distinct candidates kept during the search
  /// A tile's own work in the seeding budget (its window's set-up and prefilter), in candidates.
  static constexpr int kSeedTileWork = 32;
  static constexpr int kSeedTileHalfSteps = 3;   ///< a tile's translation half-width in steps
  static constexpr Scalar kSeedTileHalfRad = Scalar(5) * kDegToRad<Scalar>;  ///< and rotation half-width

  /// Keeps `c` among the distinct candidates: dropped if a kept one alike (seed_nms_*) is heavier,
  /// else it replaces the lighter alike ones; the lightest goes when the list is full.
  void offer_seed(const SeedCandidate& c) {
    auto alike = [&](const SeedCandidate& k) {
      return (k.p_xy_m - c.p_xy_m).norm() <= bp_.seed_nms_m &&
             std::abs(wrap_pi(k.heading_rad - c.heading_rad)) <= bp_.seed_nms_rad;
    };
    for (int i = 0; i < seed_count_; ++i)
      if (seed_list_[static_cast<std::size_t>(i)].log_weight >= c.log_weight && alike(seed_list_[static_cast<std::size_t>(i)]))
        return;
    int n = 0;
    for (int i = 0; i < seed_count_; ++i)
      if (!alike(seed_list_[static_cast<std::size_t>(i)])) seed_list_[static_cast<std::size_t>(n++)] = seed_list_[static_cast<std::size_t>(i)];
    seed_count_ = n;
    if (seed_count_ == kSeedKeep) {
      int lightest = 0;
      for (int i = 1; i < seed_count_; ++i)
        if (seed_list_[static_cast<std::size_t>(i)].log_weight < seed_list_[static_cast<std::size_t>(lightest)].log_weight)
          lightest = i;
      if (seed_list_[static_cast<std::size_t>(lightest)].log_weight >= c.log_weight) return;
      seed_list_[static_cast<std::size_t>(lightest)] = c;
      return;
    }
    seed_list_[static_cast<std::size_t>(seed_count_++)] = c;
  }

  /// The seeding search, resumable: the scout's profile (it begins at the start) frozen with its
  /// anchor and heading, and the tiles' plan; scanned seed_work_per_push at a time.
  struct SeedScan {
    bool active = false;
    int n = 0;                     ///< profile points (seed_points_)
    Vec2 r0 = Vec2::Zero();        ///< the first point
    Vec2 p_anchor = Vec2::Zero();  ///< the scout's position when frozen
    Scalar psi = Scalar(0);        ///< and heading
    MatchParams<Scalar> mp;        ///< a tile's window
    Scalar half_t = 0, half_r = 0, pitch_t = 0, sector_step = 0, radius = 0, nu = 0;
    Scalar x_lo = 0, x_hi = 0, y_lo = 0, y_hi = 0;
    int sectors = 0;
    int ix_lo = 0, ix_hi = -1, iy_lo = 0, iy_hi = -1;  ///< the tiles' steps from the start (on the map)
    int next = 0;  ///< the next tile, (sector * rows + row) * columns + column
  };

  /// Freezes the scout's profile and plans the tiles (see the file comment); false if the scout
  /// has no heading or too short a profile.
  bool begin_seed_scan(const Hypothesis& source) {
    SeedScan& q = scan_;
    if (!source.pdr().heading_rad(&q.psi)) return false;
    q.n = source.anchored_profile(seed_points_, &q.p_anchor);
    q.mp = source.params().match;
    if (q.n < q.mp.min_points) return false;
    q.r0 = seed_points_[0].p_xy_m;
    q.half_t = Scalar(kSeedTileHalfSteps) * q.mp.translation_step_m;
    const Scalar nr = std::floor(kSeedTileHalfRad / q.mp.rotation_step_rad + Scalar(1e-4));
    q.half_r = nr * q.mp.rotation_step_rad;
    q.mp.min_halfwidth_m = q.mp.max_halfwidth_m = q.half_t;
    q.mp.min_rotation_halfwidth_rad = q.mp.max_rotation_halfwidth_rad = q.half_r;
    q.pitch_t = Scalar(2 * kSeedTileHalfSteps + 1) * q.mp.translation_step_m;
    const Scalar pitch_r = (Scalar(2) * nr + Scalar(1)) * q.mp.rotation_step_rad;
    // Rotations: the whole circle (an indoor compass can be far off: its prior only weighs).
    q.sectors = static_cast<int>(std::ceil(Scalar(2) * kPi<Scalar> / pitch_r));
    q.sector_step = Scalar(2) * kPi<Scalar> / Scalar(q.sectors);
    // Translations: the first point (the walk's start) within k_sigma of the start, on the map.
    q.radius = q.mp.k_sigma * start_.sigma_m;
    const int nt = static_cast<int>(std::ceil(q.radius / q.pitch_t));
    const GridGeometry<Scalar>& g = map_.geometry();
    q.x_lo = g.x0_m - q.half_t;
    q.x_hi = g.x0_m + Scalar(g.nx - 1) * g.cell_m + q.half_t;
    q.y_lo = g.y0_m - q.half_t;
    q.y_hi = g.y0_m + Scalar(g.ny - 1) * g.cell_m + q.half_t;
    const Vec2& c = start_.p_xy_m;
    q.ix_lo = std::max(-nt, static_cast<int>(std::ceil((q.x_lo - c.x()) / q.pitch_t)));
    q.ix_hi = std::min(nt, static_cast<int>(std::floor((q.x_hi - c.x()) / q.pitch_t)));
    q.iy_lo = std::max(-nt, static_cast<int>(std::ceil((q.y_lo - c.y()) / q.pitch_t)));
    q.iy_hi = std::min(nt, static_cast<int>(std::floor((q.y_hi - c.y()) / q.pitch_t)));
    q.nu = bp_.evidence_dof_per_m * source.profile().window_length_m();
    q.next = 0;
    q.active = true;
    seed_count_ = 0;
    return true;
  }

  /// Scans tiles of the search into seed_list_ (each a matcher window of its own, so each yields
  /// its own best: the search's distinct minima) until `budget` work is done (see
  /// seed_work_per_push); true once every tile is done (seed_list_ then sorted, heaviest first).
  bool continue_seed_scan(long budget) {
    SeedScan& q = scan_;
    const int columns = std::max(0, q.ix_hi - q.ix_lo + 1), rows = std::max(0, q.iy_hi - q.iy_lo + 1);
    const int total = q.sectors * rows * columns;
    const Scalar sigma_h = start_.heading_sigma_rad;
    const bool compass = sigma_h < kPi<Scalar>;
    for (long done = 0; q.next < total && done < budget; ++q.next) {
      const int s = q.next / (rows * columns), iy = q.iy_lo + (q.next / columns) % rows, ix = q.ix_lo + q.next % columns;
      const Vec2 tile_first = start_.p_xy_m + Vec2(Scalar(ix), Scalar(iy)) * q.pitch_t;
      if (tile_first.x() < q.x_lo || tile_first.x() > q.x_hi || tile_first.y() < q.y_lo || tile_first.y() > q.y_hi) continue;
      if ((tile_first - start_.p_xy_m).norm() > q.radius + q.half_t * Scalar(1.4143)) continue;
      done += kSeedTileWork;
      const Scalar theta = Scalar(s) * q.sector_step;
      const Mat3 R3 = rotation_about_up<Scalar>(theta);
      const Mat2 R2 = R3.template topLeftCorner<2, 2>();
      for (int j = 0; j < q.n; ++j) {
        MagProfilePoint<Scalar>& t = tile_points_[static_cast<std::size_t>(j)];
        t = seed_points_[static_cast<std::size_t>(j)];
        t.p_xy_m = R2 * (t.p_xy_m - q.r0) + tile_first;
        t.C_b_n = R3 * t.C_b_n;
      }
      if (seed_matcher_.prepare(map_, tile_points_.data(), q.n, Mat2::Identity(), Scalar(0), q.mp) != MatchStatus::Ok)
        continue;
      ++seed_tiles_;
      const MatchSearchResult<Scalar> r = search_candidates(seed_matcher_, executor_, seed_ws_);
      seed_candidates_ += r.evaluated;
      done += r.evaluated;
      if (r.best_index < 0 || !std::isfinite(r.best_score) || !(r.best_score > Scalar(0))) continue;
      // A best on the tile's border is a slope of a minimum in the next tile, not a minimum.
      const auto xi = seed_matcher_.candidate_xi(r.best_index);
      if (seed_matcher_.on_translation_edge(r.best_index) ||
          std::abs(xi[match::kDtheta]) >= q.half_r - Scalar(0.5) * q.mp.rotation_step_rad)
        continue;
      SeedCandidate c;
      c.first_xy_m = seed_matcher_.candidate_position_xy_m(xi, 0);
      c.turn_rad = theta + xi[match::kDtheta];
      c.p_xy_m = seed_matcher_.transformed_position_xy_m(xi, Vec2(R2 * (q.p_anchor - q.r0) + tile_first));
      c.heading_rad = wrap_pi(q.psi + c.turn_rad);
      const Scalar dr = start_.sigma_m > Scalar(0) ? (c.first_xy_m - start_.p_xy_m).norm() / start_.sigma_m : Scalar(0);
      const Scalar dh = compass ? wrap_pi(c.turn_rad) / sigma_h : Scalar(0);
      c.log_weight = Scalar(-0.5) * q.nu * std::log(r.best_score) - Scalar(0.5) * (dr * dr + dh * dh);
      offer_seed(c);
    }
    if (q.next < total) return false;
    q.active = false;
    std::sort(seed_list_.begin(), seed_list_.begin() + seed_count_,
              [](const SeedCandidate& a, const SeedCandidate& b) { return a.log_weight > b.log_weight; });
    return true;
  }

  /// The heaviest seeds (at most bp_.seeds, within prune_log_weight of the best) become the
  /// bank: copies of the scout (slot 0) moved there, the scout itself last. The scout has walked
  /// on since its profile was frozen (it never matches, so its frame stays): a seed's pose now is
  /// its turn about the frozen first point applied to the scout's pose now. Returns the seeds made.
  int make_seeds() {
    // The position observations made while the scout walked weigh each seed where it puts them.
    if (observation_count_ > 0) {
      const Mat2 P_seed = Mat2::Identity() * (bp_.seed_sigma_m * bp_.seed_sigma_m);
      for (int i = 0; i < seed_count_; ++i) {
        SeedCandidate& c = seed_list_[static_cast<std::size_t>(i)];
        const Mat2 R2 = rotation_about_up<Scalar>(c.turn_rad).template topLeftCorner<2, 2>();
        for (int j = 0; j < observation_count_; ++j) {
          const Observation& o = observations_[static_cast<std::size_t>(j)];
          c.log_weight += observation_log_likelihood(Vec2(R2 * (o.scout_xy_m - scan_.r0) + c.first_xy_m), P_seed, o.p_xy_m,
                                                     o.sigma_m);
        }
      }
      std::sort(seed_list_.begin(), seed_list_.begin() + seed_count_,
                [](const SeedCandidate& a, const SeedCandidate& b) { return a.log_weight > b.log_weight; });
      observations_used_ += observation_count_;
    }
    const int k_max = std::min({bp_.seeds, MaxHypotheses, seed_count_});
    Scalar psi = scan_.psi;
    (void)slot_[0]->pdr().heading_rad(&psi);
    const Vec2 p_now = slot_[0]->pose().p_n_m.template head<2>();
    int made = 0;
    for (int i = k_max - 1; i >= 0; --i) {
      const SeedCandidate& c = seed_list_[static_cast<std::size_t>(i)];
      const Scalar lw = c.log_weight - seed_list_[0].log_weight;
      if (lw < -bp_.prune_log_weight) continue;
      const int k = i == 0 ? 0 : MaxHypotheses - i;  // slot 0 (the scout) last
      if (k != 0) {
        slot_[static_cast<std::size_t>(k)].reset();
        slot_[static_cast<std::size_t>(k)].emplace(*slot_[0]);
      }
      Hypothesis& h = *slot_[static_cast<std::size_t>(k)];
      h.set_attempts(true);
      const Mat2 R2 = rotation_about_up<Scalar>(c.turn_rad).template topLeftCorner<2, 2>();
      h.reseed(Vec2(R2 * (p_now - scan_.r0) + c.first_xy_m), bp_.seed_sigma_m, wrap_pi(psi + c.turn_rad),
               bp_.seed_heading_sigma_rad);
      Slot& sl = info_[static_cast<std::size_t>(k)];
      sl = Slot();
      sl.live = true;
      sl.log_weight = lw;
      count_ = std::max(count_, k + 1);
      ++made;
    }
    return made;
  }

  /// The seeding, from the scout (see the file comment): the profile frozen once it is long
  /// enough, its tiles scanned over the following pushes, then the seeds made.
  void seed_from_scout(double t_s) {
    const double t0 = clock_ ? clock_() : 0.0;
    if (!scan_.active) {
      // After a search that found nothing, the next one waits for match_interval_m more walking.
      const Scalar walked = slot_[0]->profile().walked_length_m();
      if (walked < next_scout_search_walked_m_) return;
      next_scout_search_walked_m_ = walked + slot_[0]->params().match_interval_m;
      if (!begin_seed_scan(*slot_[0])) return;
      seed_scan_began_s_ = t_s;
    }
    const bool done = continue_seed_scan(bp_.seed_work_per_push);
    if (clock_) seed_search_s_ += clock_() - t0;
    if (!done || seed_count_ == 0) return;  // more tiles next push; or nothing on the map: scout on
    scouting_ = false;
    seeded_at_s_ = t_s;
    seeds_made_ = make_seeds();
  }

  /// The particle acquisition (SeedAcquisition::Particles): the scout's new profile points weigh
  /// the particles; once they have converged, the scout becomes the bank's one hypothesis there.
  void particles_from_scout(double t_s) {
    const double t0 = clock_ ? clock_() : 0.0;
    const int fed = feed_particles(*slot_[0]);
    if (clock_) seed_search_s_ += clock_() - t0;
    if (fed > 0 && pf_->estimate().converged) seed_from_particles(t_s);
  }

  /// Feeds the particles the profile points of `source` that they have not seen (its odometry
  /// frame: fixes leave it untouched); while its magnetometer is held off the points move the
  /// particles without weighing them. Returns the points fed.
  int feed_particles(const Hypothesis& source) {
    const MagProfileBuffer<Scalar, 0, ProfileCapacity>& prof = source.profile();
    const int n = prof.point_count();
    int first = n;
    while (first > 0 && prof.point(first - 1).t_end_s > pf_last_t_end_s_) --first;
    const bool weigh = !source.magnetometer_held();
    for (int i = first; i < n; ++i) {
      const MagProfilePoint<Scalar>& q = prof.point(i);
      const Vec2 dq = pf_have_q_ ? Vec2(q.p_xy_m - pf_last_q_) : Vec2(Vec2::Zero());
      (void)pf_->update(dq, q.C_b_n, q.m_b_uT, weigh);
      pf_last_q_ = q.p_xy_m;
      pf_have_q_ = true;
      pf_last_t_end_s_ = q.t_end_s;
    }
    return n - first;
  }

  /// After the acquisition (particle_tracking): the best's new points to the particles, and while
  /// they have converged their pose to every live hypothesis each particle_fix_interval_m.
  void particles_track() {
    const double t0 = clock_ ? clock_() : 0.0;
    const Hypothesis& source = *slot_[static_cast<std::size_t>(best_index())];
    if (feed_particles(source) > 0 && pf_->walked_m() - pf_fix_walked_m_ >= bp_.particle_fix_interval_m &&
        pf_->estimate().converged) {
      const ParticleEstimate<Scalar>& e = pf_->estimate();
      Vec2 p = Vec2::Zero();
      Scalar psi = Scalar(0);
      if (particle_pose(source, &p, &psi)) {
        const Scalar k2 = bp_.particle_fix_sigma_scale * bp_.particle_fix_sigma_scale;
        const Scalar floor2 = bp_.particle_fix_min_sigma_m * bp_.particle_fix_min_sigma_m;
        const Mat2 R = e.P_xy_m2 * k2 + Mat2::Identity() * floor2;
        const Scalar sh = std::max(bp_.particle_fix_min_heading_sigma_rad, bp_.particle_fix_sigma_scale * e.turn_sigma_rad);
        for_each_live([&](Hypothesis& h, int) { (void)h.apply_pose_observation(p, R, psi, sh); });
        pf_fix_walked_m_ = pf_->walked_m();
        ++particle_fixes_;
      }
    }
    if (clock_) seed_search_s_ += clock_() - t0;
  }

  /// The particles' mean pose now: their position carried by the scout's odometry since its last
  /// profile point, turned and scaled by the particles' mean; and the scout's odometry heading
  /// turned. False if the scout has no heading.
  bool particle_pose(const Hypothesis& h, Vec2* p_xy_m, Scalar* heading_rad) const {
    const ParticleEstimate<Scalar>& e = pf_->estimate();
    Scalar psi_odo = Scalar(0);
    if (!device_heading<Scalar>(h.pdr().odometry_C_b_n(), &psi_odo)) return false;
    const Scalar c = std::cos(e.turn_rad), s = std::sin(e.turn_rad);
    const Vec2 d = pf_have_q_ ? Vec2(h.pdr().odometry_xy_m() - pf_last_q_) : Vec2(Vec2::Zero());
    *p_xy_m = e.p_xy_m + e.scale * Vec2(c * d.x() - s * d.y(), s * d.x() + c * d.y());
    *heading_rad = wrap_pi(psi_odo + e.turn_rad);
    return true;
  }

  void seed_from_particles(double t_s) {
    const ParticleEstimate<Scalar>& e = pf_->estimate();
    particles_at_acquisition_ = pf_->size();
    particle_walk_at_acquisition_m_ = pf_->walked_m();
    Vec2 p = Vec2::Zero();
    Scalar psi = Scalar(0);
    if (!particle_pose(*slot_[0], &p, &psi)) return;
    const Scalar sigma = std::max(bp_.seed_sigma_m, largest_sigma_m(e.P_xy_m2));
    Hypothesis& h = *slot_[0];
    h.set_attempts(!bp_.particle_tracking || bp_.match_while_particles_track);
    if (!h.reseed(p, sigma, psi, std::max(bp_.seed_heading_sigma_rad, e.turn_sigma_rad))) return;
    info_[0] = Slot();
    info_[0].live = true;
    scouting_ = false;
    seeded_at_s_ = t_s;
    seeds_made_ = 1;
    if (bp_.particle_tracking) pf_->set_tracking();
  }

  /// Lost and found (see the file comment).
  void maybe_respread() {
    if (!converged_) return;
    const int b = best_index();
    Slot& sb = info_[static_cast<std::size_t>(b)];
    Hypothesis& best = *slot_[static_cast<std::size_t>(b)];
    const LocatorEpoch<Scalar> pose = best.pose();
    // Once per lineage: a best whose own scale was (or whose ancestor's was) re-spread is not again
    // for its scale, so a walker whose steps are truly that much off the model is not re-spread
    // for ever.
    const bool scale_off = bp_.lost_scale_deviation > Scalar(0) && !sb.scale_respread && std::isfinite(pose.step_scale) &&
                           std::abs(pose.step_scale - Scalar(1)) > bp_.lost_scale_deviation;
    if (!scale_off && (bp_.lost_after <= 0 || sb.unused_run < bp_.lost_after)) return;
    if (!std::isfinite(pose.heading_rad)) return;
    const Scalar r = respread_radius_;
    const Vec2 p0 = pose.p_n_m.template head<2>();
    const Vec2 offsets[5] = {Vec2::Zero(), Vec2(r, 0), Vec2(-r, 0), Vec2(0, r), Vec2(0, -r)};
    const Scalar turns[3] = {Scalar(0), Scalar(30) * kDegToRad<Scalar>, Scalar(-30) * kDegToRad<Scalar>};
    for (const Vec2& d : offsets)
      for (const Scalar dpsi : turns) {
        if (d.isZero() && dpsi == Scalar(0)) continue;  // the best itself
        int k = -1;
        for (int i = 0; i < MaxHypotheses && k < 0; ++i)
          if (!info_[static_cast<std::size_t>(i)].live) k = i;
        if (k < 0) break;
        slot_[static_cast<std::size_t>(k)].reset();
        slot_[static_cast<std::size_t>(k)].emplace(best);
        slot_[static_cast<std::size_t>(k)]->reseed(p0 + d, Scalar(0.5) * r, wrap_pi(pose.heading_rad + dpsi),
                                                   Scalar(15) * kDegToRad<Scalar>);
        if (scale_off) slot_[static_cast<std::size_t>(k)]->reset_step_scale();
        Slot& s = info_[static_cast<std::size_t>(k)];
        s = Slot();
        s.live = true;
        s.log_weight = sb.log_weight;
        s.scale_respread = sb.scale_respread || scale_off;
        count_ = std::max(count_, k + 1);
      }
    sb.unused_run = 0;
    sb.scale_respread = sb.scale_respread || scale_off;
    converged_ = false;
    ++respreads_;
    respread_radius_ = std::min(Scalar(2) * respread_radius_, bp_.max_respread_radius_m);
  }

  template <class F>
  void for_each_live(F&& f) {
    for (int k = 0; k < count_; ++k)
      if (info_[static_cast<std::size_t>(k)].live) f(*slot_[static_cast<std::size_t>(k)], k);
  }

  template <class Push>
  SamplePush push_all(Push&& push) {
    if (!is_valid()) return SamplePush::NotFinite;
    SamplePush result = SamplePush::Accepted;
    bool first = true;
    for_each_live([&](Hypothesis& h, int) {
      const SamplePush s = push(h);
      if (first) result = s;
      first = false;
    });
    collect();
    return result;
  }

  /// Events (attempts: the rounds' evidence) and epochs (in lockstep: every hypothesis has the
  /// same samples, so the same epochs).
  void collect() {
    // The scout's first_match_m is seed_profile_m.
    if (scouting_ && pf_) {
      if (slot_[0]->started()) particles_from_scout(slot_[0]->pose().t_s);
    } else if (pf_ && bp_.particle_tracking) {
      particles_track();
    } else if (scouting_ && slot_[0]->started() && slot_[0]->profile_long_enough()) {
      seed_from_scout(slot_[0]->pose().t_s);
    }
    bool attempted = false;
    for_each_live([&](Hypothesis& h, int k) {
      LocatorEvent<Scalar> ev;
      while (h.pop_event(&ev)) {
        Slot& s = info_[static_cast<std::size_t>(k)];
        ++s.attempts;
        const bool ok = ev.match.status == MatchStatus::Ok && std::isfinite(ev.match.best_score) &&
                        ev.match.best_score > Scalar(0);
        s.cost = ok ? ev.match.best_score : std::numeric_limits<Scalar>::quiet_NaN();
        s.unused_run = ev.accepted ? 0 : s.unused_run + 1;
        events_.push_back(Event{ev, k});
        attempted = true;
      }
    });
    if (attempted) {
      maybe_close_round();
      maybe_respread();
    }
    // Epochs: one from each live hypothesis per output time.
    for (;;) {
      bool any = false, all = true;
      for_each_live([&](Hypothesis& h, int k) {
        if (h.pop_epoch(&epoch_scratch_[static_cast<std::size_t>(k)]))
          any = true;
        else
          all = false;
      });
      if (!any) break;
      if (all) epochs_.push_back(combine(epoch_scratch_));
    }
  }

  void maybe_close_round() {
    bool all = true, saturated = false;
    for_each_live([&](Hypothesis&, int k) {
      const Slot& s = info_[static_cast<std::size_t>(k)];
      all = all && s.attempts > 0;
      saturated = saturated || s.attempts >= kRoundAttempts;
    });
    if (!all && !saturated) return;
    Scalar best_cost = std::numeric_limits<Scalar>::infinity();
    for_each_live([&](Hypothesis&, int k) {
      const Slot& s = info_[static_cast<std::size_t>(k)];
      if (std::isfinite(s.cost) && s.cost < best_cost) best_cost = s.cost;
    });
    if (std::isfinite(best_cost)) {
      ++rounds_;
      const Scalar miss = std::log(bp_.miss_cost_ratio);
      for_each_live([&](Hypothesis& h, int k) {
        Slot& s = info_[static_cast<std::size_t>(k)];
        Scalar log_ratio = std::isfinite(s.cost) ? std::log(s.cost / best_cost) : miss;
        if (!on_map(h)) log_ratio += miss;  // standing off the mapped area
        s.log_weight -= Scalar(0.5) * nu_ * log_ratio;
      });
      prune();
    }
    for_each_live([&](Hypothesis&, int k) {
      Slot& s = info_[static_cast<std::size_t>(k)];
      s.attempts = 0;
      s.cost = std::numeric_limits<Scalar>::quiet_NaN();
    });
  }

  bool on_map(const Hypothesis& h) const {
    const LocatorEpoch<Scalar> p = h.pose();
    int ix = 0, iy = 0;
    if (!map_.geometry().cell_of(Vec2(p.p_n_m.x(), p.p_n_m.y()), &ix, &iy)) return false;
    return map_.cell_valid(ix, iy);
  }

  void prune() {
    const int b = best_index();
    const Scalar top = info_[static_cast<std::size_t>(b)].log_weight;
    for_each_live([&](Hypothesis&, int k) {
      Slot& s = info_[static_cast<std::size_t>(k)];
      if (s.log_weight < top - bp_.prune_log_weight) s.live = false;
    });
    // Merge: of two alike hypotheses the lighter goes, its weight joins the heavier.
    for (int a = 0; a < count_; ++a) {
      for (int c = 0; c < count_; ++c) {
        Slot& sa = info_[static_cast<std::size_t>(a)];
        Slot& sc = info_[static_cast<std::size_t>(c)];
        if (a == c || !sa.live || !sc.live || sa.log_weight < sc.log_weight) continue;
        const LocatorEpoch<Scalar> pa = slot_[static_cast<std::size_t>(a)]->pose();
        const LocatorEpoch<Scalar> pc = slot_[static_cast<std::size_t>(c)]->pose();
        const Scalar d = (pa.p_n_m - pc.p_n_m).template head<2>().norm();
        const Scalar dh = std::abs(wrap_pi(pa.heading_rad - pc.heading_rad));
        if (d <= bp_.merge_distance_m && dh <= bp_.merge_heading_rad) {
          const Scalar m = std::max(sa.log_weight, sc.log_weight);
          sa.log_weight = m + std::log(std::exp(sa.log_weight - m) + std::exp(sc.log_weight - m));
          sc.live = false;
        }
      }
    }
  }

  Epoch combine(const std::array<LocatorEpoch<Scalar>, MaxHypotheses>& e) {
    const int b = best_index();
    Epoch out = e[static_cast<std::size_t>(b)];
    if (scouting_) return scout_epoch(out);
    const Scalar top = info_[static_cast<std::size_t>(b)].log_weight;
    std::array<Scalar, MaxHypotheses> w{};
    Scalar sum = Scalar(0);
    for (int k = 0; k < count_; ++k)
      if (info_[static_cast<std::size_t>(k)].live) {
        w[static_cast<std::size_t>(k)] = std::exp(info_[static_cast<std::size_t>(k)].log_weight - top);
        sum += w[static_cast<std::size_t>(k)];
      }
    Scalar sum_sq = Scalar(0);
    Vec2 mean = Vec2::Zero();
    for (int k = 0; k < count_; ++k)
      if (info_[static_cast<std::size_t>(k)].live) {
        w[static_cast<std::size_t>(k)] /= sum;
        sum_sq += w[static_cast<std::size_t>(k)] * w[static_cast<std::size_t>(k)];
        mean += w[static_cast<std::size_t>(k)] * e[static_cast<std::size_t>(k)].p_n_m.template head<2>();
      }
    // The position is the weighted mean (the least-squares estimate while the hypotheses
    // disagree; the best's own once it holds the weight), its covariance the best's plus the
    // hypotheses' weighted spread about the mean.
    Mat2 spread = Mat2::Zero();
    const Vec2 pb = out.p_n_m.template head<2>();
    out.p_n_m.template head<2>() = mean;
    bool clustered = true;
    out.clusters = 0;
    std::array<int, MaxHypotheses> cluster{};
    for (int k = 0; k < count_; ++k) {
      if (!info_[static_cast<std::size_t>(k)].live) continue;
      const Vec2 d = e[static_cast<std::size_t>(k)].p_n_m.template head<2>() - pb;
      const Vec2 dm = e[static_cast<std::size_t>(k)].p_n_m.template head<2>() - mean;
      spread += w[static_cast<std::size_t>(k)] * dm * dm.transpose();
      if (w[static_cast<std::size_t>(k)] > Scalar(0.01) && d.norm() > bp_.cluster_radius_m) clustered = false;
      // Clusters: single linkage over cluster_radius_m.
      cluster[static_cast<std::size_t>(k)] = -1;
      for (int j = 0; j < k; ++j) {
        if (!info_[static_cast<std::size_t>(j)].live) continue;
        const Vec2 dj = e[static_cast<std::size_t>(k)].p_n_m.template head<2>() - e[static_cast<std::size_t>(j)].p_n_m.template head<2>();
        if (dj.norm() <= bp_.cluster_radius_m) {
          const int from = cluster[static_cast<std::size_t>(k)], to = cluster[static_cast<std::size_t>(j)];
          if (from < 0) {
            cluster[static_cast<std::size_t>(k)] = to;
          } else if (from != to) {
            for (int i = 0; i <= k; ++i)
              if (info_[static_cast<std::size_t>(i)].live && cluster[static_cast<std::size_t>(i)] == from)
                cluster[static_cast<std::size_t>(i)] = to;
            --out.clusters;
          }
        }
      }
      if (cluster[static_cast<std::size_t>(k)] < 0) {
        cluster[static_cast<std::size_t>(k)] = k;
        ++out.clusters;
      }
    }
    out.P_xy_m2 += spread;
    out.sigma_m = largest_sigma_m(out.P_xy_m2);
    out.hypotheses = live_count();
    out.best_weight = w[static_cast<std::size_t>(b)];
    out.ess = Scalar(1) / sum_sq;
    out.converged = rounds_ > 0 && out.best_weight >= bp_.converged_weight && clustered;
    if (pf_ && bp_.particle_tracking) {
      // The particles decide: converged while they are; their clusters.
      out.converged = pf_->estimate().converged;
      out.clusters = pf_->estimate().clusters;
    }
    if (out.converged && !converged_) respread_radius_ = out.hypotheses == 1 ? bp_.respread_radius_m : respread_radius_;
    converged_ = out.converged;
    if (have_track_map_ && converged_ != on_track_map_) {
      on_track_map_ = converged_;
      for_each_live([&](Hypothesis& h, int) { h.set_map(on_track_map_ ? track_map_ : map_); });
    }
    out.hypothesis = b;
    if (out.converged && !std::isfinite(converged_at_s_)) converged_at_s_ = out.t_s;
    return out;
  }

  /// While the scout builds its profile: with a compass its pose; without, the start position
  /// (the mean of the start moved along the walk in every heading), its sigma widened by the
  /// walk's displacement, and no heading.
  Epoch scout_epoch(Epoch out) const {
    out.hypotheses = 0;
    out.clusters = 0;
    out.hypothesis = -1;
    out.converged = false;
    if (pf_) {
      // The particles' weighted mean and spread; a heading once their turns agree.
      const ParticleEstimate<Scalar>& e = pf_->estimate();
      Vec2 p = Vec2::Zero();
      Scalar psi = Scalar(0);
      const bool pose = particle_pose(*slot_[0], &p, &psi);
      out.p_n_m.template head<2>() = pose ? p : e.p_xy_m;
      out.P_xy_m2 = e.P_xy_m2 + Mat2::Identity() * (bp_.seed_sigma_m * bp_.seed_sigma_m);
      out.sigma_m = largest_sigma_m(out.P_xy_m2);
      out.clusters = e.clusters;
      out.ess = e.ess;
      out.best_weight = e.weight_near;
      const bool turned = pose && e.turn_sigma_rad < kParticleHeadingSigmaRad;
      out.heading_rad = turned ? psi : std::numeric_limits<Scalar>::quiet_NaN();
      out.heading_sigma_rad = turned ? e.turn_sigma_rad : std::numeric_limits<Scalar>::quiet_NaN();
      return out;
    }
    if (start_.heading_sigma_rad < kPi<Scalar>) return out;
    const Vec2 d = out.p_n_m.template head<2>() - start_.p_xy_m;  // the scout's walk so far
    out.p_n_m.template head<2>() = start_.p_xy_m;
    out.P_xy_m2 += Mat2::Identity() * d.squaredNorm();
    out.sigma_m = largest_sigma_m(out.P_xy_m2);
    out.heading_rad = std::numeric_limits<Scalar>::quiet_NaN();
    out.heading_sigma_rad = std::numeric_limits<Scalar>::quiet_NaN();
    return out;
  }

  HypothesisBankParams<Scalar> bp_;
  GridMapView<Scalar> map_;
  GridMapView<Scalar> track_map_;  // with set_track_map()
  bool have_track_map_ = false, on_track_map_ = false;
  LocatorStart<Scalar> start_;
  SearchExecutor* executor_ = nullptr;
  const char* invalid_reason_ = nullptr;
  Scalar nu_ = Scalar(1);
  int count_ = 0;
  int rounds_ = 0;
  int respreads_ = 0;
  bool converged_ = false;
  Scalar respread_radius_ = Scalar(1);
  double converged_at_s_ = std::numeric_limits<double>::quiet_NaN();
  std::array<LazyOptional<Hypothesis>, MaxHypotheses> slot_;  // untouched until a hypothesis is made
  std::array<Slot, MaxHypotheses> info_;
  std::array<LocatorEpoch<Scalar>, MaxHypotheses> epoch_scratch_;  ///< one output time's epochs
  RingQueue<Event, kEventCapacity> events_;
  RingQueue<Epoch, kEpochCapacity> epochs_;
  // Position seeding.
  bool seeding_ = false;   ///< made in the seeding mode
  bool scouting_ = false;  ///< the scout still builds its profile
  double seeded_at_s_ = std::numeric_limits<double>::quiet_NaN();
  int seeds_made_ = 0;
  long seed_tiles_ = 0, seed_candidates_ = 0;
  std::array<Observation, kMaxObservations> observations_{};  ///< the scout's, for its seeds
  int observation_count_ = 0;
  int observations_used_ = 0;
  double seed_search_s_ = 0;
  double seed_scan_began_s_ = std::numeric_limits<double>::quiet_NaN();
  Scalar next_scout_search_walked_m_ = Scalar(0);  ///< the scout's next search at this walking
  double (*clock_)() = nullptr;
  typename Hypothesis::Matcher seed_matcher_;
  LazyWorkspaces<typename Hypothesis::Workspace, MaxWorkers> seed_ws_;
  std::array<MagProfilePoint<Scalar>, ProfileCapacity> seed_points_{}, tile_points_{};
  std::array<SeedCandidate, kSeedKeep> seed_list_{};
  SeedScan scan_;
  int seed_count_ = 0;
  // The particle acquisition.
  LazyOptional<ParticleFilter> pf_;
  double pf_last_t_end_s_ = -std::numeric_limits<double>::infinity();  ///< the last profile point fed
  Vec2 pf_last_q_ = Vec2::Zero();  ///< and its odometry position
  bool pf_have_q_ = false;
  Scalar pf_fix_walked_m_ = Scalar(0);  ///< the particles' walked_m() at their last fix
  long particle_fixes_ = 0;
  int particles_at_acquisition_ = 0;
  Scalar particle_walk_at_acquisition_m_ = Scalar(0);
};

}  // namespace mfm
