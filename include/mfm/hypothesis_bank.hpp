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
/// (refused by the gate or at the window's edge, off the map), copies of it are spread around it
/// (Locator::reseed: four positions at the re-spread radius and its own, each at -30, 0, +30 deg)
/// with its weight; the radius starts at `respread_radius_m` and doubles at each re-spread up to
/// `max_respread_radius_m` until the bank has converged to one hypothesis again.
/// With no compass the hypotheses match from `first_match_m` of profile on, before it is full.
///
/// Output: the best hypothesis's epoch (attitude, heading, scale, match state) at the weighted
/// mean position of the hypotheses, its covariance widened by their weighted spread (so sigma
/// covers them), the number of hypotheses and clusters, and whether it has converged. Events are those of every hypothesis, tagged with its index.
///
/// Core header: fixed-size storage (large: allocate once), no allocation, exceptions, I/O or
/// threads on the per-sample path.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include "mfm/locator.hpp"

namespace mfm {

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
  Scalar respread_radius_m = Scalar(4);      ///< first re-spread radius; it doubles while lost
  Scalar max_respread_radius_m = Scalar(32);

  const char* invalid_reason() const {
    if (!(hypotheses >= 1)) return "hypotheses must be >= 1";
    if (!(evidence_dof_per_m > Scalar(0)) || !std::isfinite(evidence_dof_per_m)) return "evidence_dof_per_m must be > 0";
    if (!(miss_cost_ratio >= Scalar(1)) || !std::isfinite(miss_cost_ratio)) return "miss_cost_ratio must be >= 1";
    if (!(prune_log_weight > Scalar(0)) || !std::isfinite(prune_log_weight)) return "prune_log_weight must be > 0";
    if (!(merge_distance_m >= Scalar(0)) || !(merge_heading_rad >= Scalar(0))) return "merge limits must be >= 0";
    if (!(converged_weight > Scalar(0) && converged_weight <= Scalar(1))) return "converged_weight must be in (0, 1]";
    if (!(cluster_radius_m > Scalar(0)) || !std::isfinite(cluster_radius_m)) return "cluster_radius_m must be > 0";
    if (!(first_match_m >= Scalar(0)) || !std::isfinite(first_match_m)) return "first_match_m must be >= 0";
    if (lost_after < 0 || !(respread_radius_m > Scalar(0)) || !(max_respread_radius_m >= respread_radius_m) ||
        !std::isfinite(max_respread_radius_m))
      return "lost_after must be >= 0, 0 < respread_radius_m <= max_respread_radius_m";
    return nullptr;
  }
};

/// One matching attempt of one hypothesis.
template <class Scalar_>
struct BankEvent {
  LocatorEvent<Scalar_> event;
  int hypothesis = -1;
};

template <class Scalar_, int ProfileCapacity = 64, std::size_t MaxWorkers = 8, int MaxHypotheses = 24>
class HypothesisBank {
 public:
  using Scalar = Scalar_;
  using Hypothesis = Locator<Scalar, ProfileCapacity, MaxWorkers>;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  using Epoch = LocatorEpoch<Scalar>;
  using Event = BankEvent<Scalar>;
  static constexpr int kMaxHypotheses = MaxHypotheses;
  /// A round closes at the latest when one hypothesis has made this many attempts in it.
  static constexpr int kRoundAttempts = 3;
  static constexpr int kEventCapacity = 64;
  static constexpr int kEpochCapacity = 64;

  /// `start`'s heading and heading sigma are the compass prior (sigma >= pi: none). The
  /// hypotheses' headings are start.heading_rad + 2 pi k / n, each with sigma pi / n (at most the
  /// prior's), applied at the start time; those the prior puts below prune_log_weight are not made.
  HypothesisBank(const LocatorParams<Scalar>& params, const HypothesisBankParams<Scalar>& bank,
                 const GridMapView<Scalar>& map, const LocatorStart<Scalar>& start, SearchExecutor* executor = nullptr)
      : bp_(bank), map_(map) {
    invalid_reason_ = bank.invalid_reason();
    if (!invalid_reason_ && bank.hypotheses > MaxHypotheses) invalid_reason_ = "more hypotheses than the bank holds";
    if (!invalid_reason_ && params.mode == LocateMode::kPdr) invalid_reason_ = "the bank needs a matching mode";
    if (invalid_reason_) return;
    nu_ = bank.evidence_dof_per_m * params.match_interval_m;
    respread_radius_ = bank.respread_radius_m;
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
  /// Times the lost best was re-spread.
  int respreads() const { return respreads_; }
  /// Time of the first epoch at which the bank had converged (NaN: not yet).
  double converged_at_s() const { return converged_at_s_; }

 private:
  struct Slot {
    bool live = false;
    Scalar log_weight = Scalar(0);
    int attempts = 0;                                   ///< in the current round
    Scalar cost = std::numeric_limits<Scalar>::quiet_NaN();  ///< latest Ok best cost in the round
    int unused_run = 0;                                 ///< attempts in a row not used as fixes
  };

  /// Lost and found (see the file comment).
  void maybe_respread() {
    if (bp_.lost_after <= 0 || !converged_) return;
    const int b = best_index();
    Slot& sb = info_[static_cast<std::size_t>(b)];
    if (sb.unused_run < bp_.lost_after) return;
    Hypothesis& best = *slot_[static_cast<std::size_t>(b)];
    const LocatorEpoch<Scalar> pose = best.pose();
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
        Slot& s = info_[static_cast<std::size_t>(k)];
        s = Slot();
        s.live = true;
        s.log_weight = sb.log_weight;
        count_ = std::max(count_, k + 1);
      }
    sb.unused_run = 0;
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
    const Eigen::SelfAdjointEigenSolver<Mat2> es(out.P_xy_m2);
    out.sigma_m = std::sqrt(std::max(es.eigenvalues()[1], Scalar(0)));
    out.hypotheses = live_count();
    out.best_weight = w[static_cast<std::size_t>(b)];
    out.ess = Scalar(1) / sum_sq;
    out.converged = rounds_ > 0 && out.best_weight >= bp_.converged_weight && clustered;
    if (out.converged && !converged_) respread_radius_ = out.hypotheses == 1 ? bp_.respread_radius_m : respread_radius_;
    converged_ = out.converged;
    out.hypothesis = b;
    if (out.converged && !std::isfinite(converged_at_s_)) converged_at_s_ = out.t_s;
    return out;
  }

  HypothesisBankParams<Scalar> bp_;
  GridMapView<Scalar> map_;
  const char* invalid_reason_ = nullptr;
  Scalar nu_ = Scalar(1);
  int count_ = 0;
  int rounds_ = 0;
  int respreads_ = 0;
  bool converged_ = false;
  Scalar respread_radius_ = Scalar(1);
  double converged_at_s_ = std::numeric_limits<double>::quiet_NaN();
  std::array<std::optional<Hypothesis>, MaxHypotheses> slot_;
  std::array<Slot, MaxHypotheses> info_;
  std::array<LocatorEpoch<Scalar>, MaxHypotheses> epoch_scratch_;  ///< one output time's epochs
  RingQueue<Event, kEventCapacity> events_;
  RingQueue<Epoch, kEpochCapacity> epochs_;
};

}  // namespace mfm
