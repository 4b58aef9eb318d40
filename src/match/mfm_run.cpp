#include "mfm/match/mfm_run.hpp"

#include "mfm/heading_prior.hpp"
#include "mfm/io/text_file.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

namespace mfm::match {

namespace {

using Matcher = MagMatcher<double, kProfileCapacity>;
using Workspace = MatchWorkspace<double, kProfileCapacity>;
using Profile = MagProfileBuffer<double, 0, kProfileCapacity>;
using Point = MagProfilePoint<double>;

struct ModeName {
  LocateMode mode;
  const char* name;
};
constexpr ModeName kModeNames[] = {
    {LocateMode::kPdr, "pdr"}, {LocateMode::kMfm, "mfm"}, {LocateMode::kMfmPdr, "mfm-pdr"}, {LocateMode::kAmfmPdr, "amfm-pdr"}};

/// `P` with its eigenvalues raised to at least floor_m2 (a symmetric positive definite result).
Eigen::Matrix2d floor_covariance(const Eigen::Matrix2d& P, double floor_m2) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(0.5 * (P + P.transpose()));
  const Eigen::Vector2d l = es.eigenvalues().cwiseMax(floor_m2);
  return es.eigenvectors() * l.asDiagonal() * es.eigenvectors().transpose();
}

/// Covariance of the matched pose [x, y, psi] of the fix from the match's P_xi: J P_xi J^T with
/// J = d(r_fix, psi_fix)/d(dx, dy, dtheta, ds) (dr_dxi from MagMatcher::transformed_position_xy_m,
/// psi_fix = psi + dtheta), scaled by noise_scale^2; the position block floored at min_sigma_m per
/// axis and the heading at min_heading_sigma_rad.
Eigen::Matrix3d pose_covariance(const Eigen::Matrix4d& P_xi, const Eigen::Matrix<double, 2, 4>& dr_dxi,
                                double noise_scale, double min_sigma_m, double min_heading_sigma_rad) {
  Eigen::Matrix<double, 3, 4> J = Eigen::Matrix<double, 3, 4>::Zero();
  J.topRows<2>() = dr_dxi;
  J(2, kDtheta) = 1;
  Eigen::Matrix3d R = J * P_xi * J.transpose() * (noise_scale * noise_scale);
  R = (0.5 * (R + R.transpose())).eval();
  R.topLeftCorner<2, 2>() = floor_covariance(R.topLeftCorner<2, 2>(), min_sigma_m * min_sigma_m);
  R(2, 2) = std::max(R(2, 2), min_heading_sigma_rad * min_heading_sigma_rad);
  return R;
}

/// The matching state carried from epoch to epoch (the PDR hook).
class MfmHook {
 public:
  MfmHook(const io::Recording& rec, const map::MagneticMap& map, const MfmRunOptions& o, MfmCounters* counters,
          std::vector<MatchEvent>* events)
      : rec_(rec), view_(map.view()), o_(o), c_(counters), events_(events), profile_(o.profile), matcher_(std::make_unique<Matcher>()) {
    const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    threads_ = std::max(1, threads);
  }

  void operator()(Pdrd& pdr, double t, PdrMotion, pdr::EpochNote* note) {
    const Eigen::Vector2d p_now = pdr.position_n_m().head<2>();
    if (!started_) {
      started_ = true;
      p_rel_ = p_now;
      // Magnetometer samples before the start are not part of the profile.
      while (im_ < rec_.mag_uT.size() && rec_.mag_uT[im_].t_s < t - kMagPairing_s) ++im_;
    } else {
      p_rel_ += R_undo_.topLeftCorner<2, 2>() * (p_now - p_last_);
    }
    p_last_ = p_now;
    // The profile stays in the PDR's fix-free frame: the heading the fixes turned is undone.
    const Eigen::Matrix3d C_b_n = R_undo_ * pdr.filter().nominal.ins.C_b_n;
    while (im_ < rec_.mag_uT.size() && rec_.mag_uT[im_].t_s <= t) {
      const io::Vec3Sample& m = rec_.mag_uT[im_++];
      if (m.t_s >= t - kMagPairing_s) (void)profile_.push(m.t_s, p_rel_, C_b_n, m.v);  // refused samples are counted there
    }

    if (profile_.full() && profile_.walked_length_m() - last_attempt_walked_m_ >= o_.match_interval_m) {
      last_attempt_walked_m_ = profile_.walked_length_m();
      attempt(pdr, t, p_now, note);
    } else {
      note->match = have_fix_ ? "coasting" : "waiting";
    }
    if (o_.mode == LocateMode::kMfm) note->offset_xy_m = offset_xy_m_;
  }

 private:
  static constexpr double kMagPairing_s = 0.05;  ///< a magnetometer sample goes with an IMU epoch this close

  void attempt(Pdrd& pdr, double t, const Eigen::Vector2d& p_now, pdr::EpochNote* note) {
    ++c_->attempts;
    note->event = true;
    events_->emplace_back();
    MatchEvent& ev = events_->back();
    ev.t_s = t;
    const auto t0 = std::chrono::steady_clock::now();
    // The profile anchored at the current output position: the PDR's (feedback modes) or the PDR's
    // plus the mfm mode's offset.
    const Eigen::Vector2d p_out = p_now + (o_.mode == LocateMode::kMfm ? offset_xy_m_ : Eigen::Vector2d::Zero());
    // ... and turned by the fixes' heading correction so far (one rigid rotation: the matcher's
    // own model), its current end on the output position.
    const Eigen::Matrix3d R_redo = R_undo_.transpose();
    const int n = std::min(profile_.point_count(), kProfileCapacity);
    const int first = profile_.point_count() - n;
    for (int i = 0; i < n; ++i) {
      Point& q = points_[static_cast<std::size_t>(i)];
      q = profile_.point(first + i);
      q.p_xy_m = R_redo.topLeftCorner<2, 2>() * (q.p_xy_m - p_rel_) + p_out;
      q.C_b_n = R_redo * q.C_b_n;
    }
    Eigen::Matrix2d P_out = pdr.position_covariance_xy_m2();
    if (o_.mode == LocateMode::kMfm && have_fix_) P_out = R_fix_ + (P_out - P_pdr_at_fix_);
    P_out = floor_covariance(P_out, 1e-6);
    double heading_sigma = 0;
    if (!pdr.heading_sigma_rad(&heading_sigma) || !std::isfinite(heading_sigma)) heading_sigma = kPi<double>;

    // After successive misses (the window held no match: off the map, or the best on its border),
    // the search looks wider than the filter's covariance says (the gate still tests the fix).
    const bool widen = o_.widen_after > 0 && misses_ >= o_.widen_after;
    const Eigen::Matrix2d P_search = widen ? Eigen::Matrix2d(P_out * (o_.widen_factor * o_.widen_factor)) : P_out;
    const MatchStatus ps = matcher_->prepare(view_, points_.data(), n, P_search, heading_sigma, o_.match);
    MatchResult<double> r;
    if (ps == MatchStatus::Ok) {
      const MatchSearchResult<double> s = parallel_search(*matcher_, threads_, &workspaces_);
      r = matcher_->finish(s, workspaces_[0]);
      c_->candidates += s.evaluated;
    } else {
      r.status = ps;
    }
    c_->search_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    note->match_score = r.best_score;
    ev.status = r.status;
    ev.prior_xy_m = p_out;
    ev.P_prior_xy_m2 = P_out;
    ev.best_score = r.best_score;
    ev.second_score = r.second_score;
    ev.sigma0_uT = r.sigma0_uT;
    ev.xi = r.xi;
    ev.candidates = r.candidate_count;
    ev.at_edge = r.status == MatchStatus::Ok && r.at_translation_edge;
    ev.window_m = r.translation_halfwidth_m;  // 0 when prepare() failed
    ev.widened = widen;
    if (widen) ++c_->widened;

    switch (r.status) {
      case MatchStatus::Ok: break;
      case MatchStatus::ProfileTooShort: ++c_->profile_too_short; note->match = "failed"; return;
      case MatchStatus::NoValidCandidate: ++c_->no_valid_candidate; ++misses_; note->match = "off-map"; return;
      case MatchStatus::NotObservable: ++c_->not_observable; note->match = "flat"; return;
      case MatchStatus::InvalidInput: ++c_->other_failures; note->match = "failed"; return;
    }

    // The fix for now: the refined xi applied to the current (anchored) position (Eq. 18).
    Eigen::Matrix<double, 2, 4> dr_dxi;
    const Eigen::Vector2d r_fix = matcher_->transformed_position_xy_m(r.xi, p_out, &dr_dxi);
    // amfm-pdr: the adaptive noise of Eqs. 23-26 at the current point (the rotation's lever arm
    // included), with the heading's; otherwise the fixed noise.
    const Eigen::Matrix3d R_pose =
        pose_covariance(r.P_xi, dr_dxi, o_.adaptive_noise_scale, o_.min_sigma_m, o_.min_heading_sigma_rad);
    const Eigen::Matrix2d R = o_.mode == LocateMode::kAmfmPdr
                                  ? Eigen::Matrix2d(R_pose.topLeftCorner<2, 2>())
                                  : Eigen::Matrix2d(Eigen::Matrix2d::Identity() * (o_.fixed_sigma_m * o_.fixed_sigma_m));
    ev.fix_xy_m = r_fix;
    ev.R_xy_m2 = R;
    if (!R.allFinite() || !r_fix.allFinite()) {
      ++c_->other_failures;
      note->match = "failed";
      return;
    }

    // The window held a match: the misses end here, unless it lies on the border (below).
    misses_ = 0;
    // The chain of unused matches this one continues (see mfm_run.hpp: confirmation and recovery).
    // A match of a widened window joins no chain: successive wide searches share most of their
    // profile, and agree with each other on a wrong place as easily as on the right one.
    const bool continues = !widen && chain_length_ > 0 && continues_chain(r_fix, r.xi, p_out);
    chain_length_ = widen ? 0 : continues ? chain_length_ + 1 : 1;
    chain_fix_xy_m_ = r_fix;
    chain_xi_ = r.xi;
    chain_prior_xy_m_ = p_out;
    ev.chain = chain_length_;
    if (!have_fix_ && std::max(chain_length_, 1) < o_.confirm_matches) {
      ++c_->pending;
      ev.decision = "pending";
      note->match = "pending";
      return;
    }
    const bool reseat = !widen && o_.reseat_after > 0 && chain_length_ >= o_.reseat_after;
    bool reseated = false;
    // A best candidate on the window's border is refused as the gate refuses (and can reseat).
    const bool at_edge = o_.refuse_window_edge && ev.at_edge;

    if (o_.mode == LocateMode::kMfm) {
      // No feedback: the gate against the output's own prediction, then the output jumps to the fix.
      const Eigen::Vector2d nu = r_fix - p_out;
      const Eigen::Matrix2d S = P_out + R;
      const double nis = nu.dot(S.ldlt().solve(nu));
      ev.nis = nis;
      if (at_edge || (o_.gate_nis > 0 && !(nis <= o_.gate_nis))) {
        if (!reseat) {
          reject(note, &ev, at_edge);
          return;
        }
        reseated = true;
      }
      offset_xy_m_ += nu;
      R_fix_ = R;
      P_pdr_at_fix_ = pdr.position_covariance_xy_m2();
    } else {
      double psi_before = 0;
      const bool have_psi = pdr.heading_rad(&psi_before);
      auto apply = [&](double gate) {
        if (o_.mode == LocateMode::kAmfmPdr && o_.heading_feedback && have_psi) {
          // The match's rotation as a heading observation, jointly with the position (one xi).
          ev.heading_sigma_rad = std::sqrt(R_pose(2, 2));
          return pdr.apply_pose_fix(r_fix, psi_before + r.xi[kDtheta], R_pose, gate, gate > 0 ? o_.gate_pose_nis : 0.0,
                                    gate > 0 ? &ev.nis_pose : nullptr);
        }
        return pdr.apply_position_fix(r_fix, R, gate);
      };
      EskfUpdateResult<double> u;
      if (at_edge)
        u.status = EskfStatus::Rejected;
      else
        u = apply(o_.gate_nis);
      ev.nis = u.nis;
      if (u.status == EskfStatus::Rejected && reseat) {
        // The filter's position is the outlier: widened to the shift, then the match applied.
        pdr.set_position_xy(pdr.position_n_m().head<2>(), std::max((r_fix - p_now).norm(), o_.min_sigma_m));
        u = apply(0);
        reseated = true;
      } else if (u.status == EskfStatus::Rejected) {
        reject(note, &ev, at_edge);
        return;
      }
      if (u.status != EskfStatus::Ok) {
        ++c_->other_failures;
        note->match = "failed";
        return;
      }
      p_last_ = pdr.position_n_m().head<2>();  // the fix's jump is not walking
      double psi_after = 0;
      if (have_psi && pdr.heading_rad(&psi_after)) {  // nor is the heading it turned
        const double dpsi = wrap_pi(psi_after - psi_before);
        R_undo_ = (R_undo_ * rotation_about_up(-dpsi)).eval();
        ev.heading_change_rad = dpsi;
      }
    }
    if (reseated) ++c_->reseats;
    ++c_->fixes;
    ev.accepted = true;
    ev.decision = reseated ? "reseat" : "fix";
    chain_length_ = 0;  // the chain holds unused matches only
    have_fix_ = true;
    note->match = "matched";
  }

  void reject(pdr::EpochNote* note, MatchEvent* ev, bool at_edge) {
    ++(at_edge ? c_->rejected_edge : c_->rejected_gate);
    if (at_edge) ++misses_;
    ev->decision = at_edge ? "edge" : "rejected";
    note->match = "rejected";
  }

  /// Whether a match (fix r_fix, xi, at output position p_out) agrees with the chain's latest: that
  /// fix carried by the output's displacement since, turned and scaled by its xi (a rigid
  /// transform of the walk, as the matcher's candidates).
  bool continues_chain(const Eigen::Vector2d& r_fix, const Eigen::Vector4d& xi, const Eigen::Vector2d& p_out) const {
    const Eigen::Matrix2d Rot = rotation_about_up(chain_xi_[kDtheta]).topLeftCorner<2, 2>();
    const Eigen::Vector2d predicted = chain_fix_xy_m_ + (1 + chain_xi_[kDs]) * (Rot * (p_out - chain_prior_xy_m_));
    return (r_fix - predicted).norm() <= o_.chain_tolerance_m &&
           std::abs(wrap_pi(xi[kDtheta] - chain_xi_[kDtheta])) <= o_.chain_tolerance_rad;
  }

  const io::Recording& rec_;
  GridMapView<double> view_;
  const MfmRunOptions& o_;
  MfmCounters* c_;
  std::vector<MatchEvent>* events_;
  Profile profile_;
  std::unique_ptr<Matcher> matcher_;
  std::vector<Workspace> workspaces_;
  std::array<Point, kProfileCapacity> points_{};
  int threads_ = 1;
  std::size_t im_ = 0;
  bool started_ = false;
  Eigen::Vector2d p_rel_ = Eigen::Vector2d::Zero();   // relative (fix-free) PDR position
  Eigen::Matrix3d R_undo_ = Eigen::Matrix3d::Identity();  // undoes the heading turned by the fixes
  Eigen::Vector2d p_last_ = Eigen::Vector2d::Zero();  // PDR position after the previous epoch
  double last_attempt_walked_m_ = -1e300;
  bool have_fix_ = false;
  int misses_ = 0;  // successive attempts whose window held no match (off the map, or at its edge)
  int chain_length_ = 0;                                    // unused matches in a consistent chain
  Eigen::Vector2d chain_fix_xy_m_ = Eigen::Vector2d::Zero();   // the chain's latest: its fix,
  Eigen::Vector4d chain_xi_ = Eigen::Vector4d::Zero();         // xi,
  Eigen::Vector2d chain_prior_xy_m_ = Eigen::Vector2d::Zero(); // and output position
  Eigen::Vector2d offset_xy_m_ = Eigen::Vector2d::Zero();  // mfm: output - PDR
  Eigen::Matrix2d R_fix_ = Eigen::Matrix2d::Zero();        // mfm: noise of the latest fix
  Eigen::Matrix2d P_pdr_at_fix_ = Eigen::Matrix2d::Zero(); // mfm: PDR covariance at the latest fix
};

}  // namespace

const char* match_status_name(MatchStatus s) {
  switch (s) {
    case MatchStatus::Ok: return "ok";
    case MatchStatus::ProfileTooShort: return "profile-too-short";
    case MatchStatus::NoValidCandidate: return "off-map";
    case MatchStatus::NotObservable: return "flat";
    case MatchStatus::InvalidInput: return "invalid";
  }
  return "unknown";
}

void write_match_events_csv(const std::vector<MatchEvent>& events, const std::filesystem::path& path, bool overwrite) {
  if (std::filesystem::exists(path) && !overwrite)
    throw std::runtime_error(path.string() + ": already exists (use --force to replace it)");
  auto sigma = [](const Eigen::Matrix2d& P) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(0.5 * (P + P.transpose()), Eigen::EigenvaluesOnly);
    return std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
  };
  std::ostringstream out;
  out << std::setprecision(10);
  out << "t_s,status,accepted,fix_x_m,fix_y_m,prior_x_m,prior_y_m,fix_sigma_m,prior_sigma_m,nis,best_score,"
         "second_score,sigma0_uT,dx_m,dy_m,dtheta_deg,ds,candidates,heading_sigma_deg,heading_change_deg,decision,chain,nis_pose,at_edge,window_m,widened\n";
  for (const MatchEvent& e : events)
    out << e.t_s << ',' << match_status_name(e.status) << ',' << (e.accepted ? 1 : 0) << ',' << e.fix_xy_m.x() << ','
        << e.fix_xy_m.y() << ',' << e.prior_xy_m.x() << ',' << e.prior_xy_m.y() << ',' << sigma(e.R_xy_m2) << ','
        << sigma(e.P_prior_xy_m2) << ',' << e.nis << ',' << e.best_score << ',' << e.second_score << ',' << e.sigma0_uT
        << ',' << e.xi[kDx] << ',' << e.xi[kDy] << ',' << e.xi[kDtheta] * kRadToDeg<double> << ',' << e.xi[kDs] << ','
        << e.candidates << ','
        << e.heading_sigma_rad * kRadToDeg<double> << ',' << e.heading_change_rad * kRadToDeg<double> << ','
        << e.decision << ',' << e.chain << ',' << e.nis_pose << ',' << (e.at_edge ? 1 : 0) << ','
        << e.window_m << ',' << (e.widened ? 1 : 0) << '\n';
  io::write_file_atomic(path, out.str());
}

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

MatchSearchResult<double> parallel_search(const MagMatcher<double, kProfileCapacity>& matcher, int threads,
                                          std::vector<Workspace>* workspaces) {
  const int count = matcher.candidate_count();
  // Below a few hundred candidates a thread costs more than it saves.
  constexpr int kMinPerThread = 256;
  const int t = std::max(1, std::min(threads, count / kMinPerThread));
  if (workspaces->size() < static_cast<std::size_t>(t)) workspaces->resize(static_cast<std::size_t>(t));
  std::vector<Workspace>& ws = *workspaces;
  std::vector<MatchSearchResult<double>> part(static_cast<std::size_t>(t));
  auto range = [&](int i) { return std::make_pair(static_cast<int>(static_cast<long>(count) * i / t),
                                                  static_cast<int>(static_cast<long>(count) * (i + 1) / t)); };
  if (t == 1) return matcher.search(0, count, ws[0]);
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(t - 1));
  for (int i = 1; i < t; ++i)
    pool.emplace_back([&, i] {
      const auto [b, e] = range(i);
      part[static_cast<std::size_t>(i)] = matcher.search(b, e, ws[static_cast<std::size_t>(i)]);
    });
  {
    const auto [b, e] = range(0);
    part[0] = matcher.search(b, e, ws[0]);
  }
  for (std::thread& th : pool) th.join();
  MatchSearchResult<double> r = part[0];
  for (int i = 1; i < t; ++i) r = merge_search_results(r, part[static_cast<std::size_t>(i)]);
  return r;
}

MfmRunResult run_mfm(const io::Recording& rec, const map::MagneticMap& map, const MfmRunOptions& o) {
  if (!o.profile.is_valid()) throw std::invalid_argument("matching: invalid profile parameters");
  if (!o.match.is_valid()) throw std::invalid_argument("matching: invalid match parameters");
  if (!(o.match_interval_m > 0) || !(o.fixed_sigma_m > 0) || !(o.min_sigma_m > 0) || !(o.gate_nis >= 0) ||
      !(o.adaptive_noise_scale > 0) || !(o.gate_pose_nis >= 0))
    throw std::invalid_argument("matching: match interval, fixed sigma and min sigma must be > 0, the gates >= 0");
  if (o.confirm_matches < 1 || o.reseat_after < 0 || !(o.chain_tolerance_m > 0) || !(o.chain_tolerance_rad > 0) ||
      o.widen_after < 0 || !(o.widen_factor >= 1) || !std::isfinite(o.widen_factor))
    throw std::invalid_argument(
        "matching: confirm_matches must be >= 1, reseat_after and widen_after >= 0, the chain tolerances > 0, "
        "widen_factor >= 1");
  MfmRunResult res;
  if (o.mode == LocateMode::kPdr) {
    res.track = pdr::run_pdr(rec, o.pdr);
    return res;
  }
  const GridGeometry<double>& g = map.geometry();
  if (g.nx < 2 || g.ny < 2) throw std::invalid_argument("matching: the map has fewer than 2 x 2 cells");
  if (rec.mag_uT.empty()) throw std::invalid_argument("matching: the recording has no magnetometer samples");
  MfmHook hook(rec, map, o, &res.counters, &res.events);
  res.track = pdr::run_pdr(rec, o.pdr, [&hook](Pdrd& pdr, double t, PdrMotion m, pdr::EpochNote* note) {
    hook(pdr, t, m, note);
  });
  return res;
}

}  // namespace mfm::match
