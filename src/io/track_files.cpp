#include "mfm/io/track_files.hpp"

#include <GeographicLib/LocalCartesian.hpp>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "mfm/frames.hpp"
#include "mfm/io/csv.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::io {

const char* motion_name(PdrMotion m) {
  switch (m) {
    case PdrMotion::Aligning: return "aligning";
    case PdrMotion::Still: return "still";
    case PdrMotion::Walking: return "walking";
    case PdrMotion::Moving: return "moving";
  }
  return "unknown";
}

const char* match_state_name(MatchState s) {
  switch (s) {
    case MatchState::None: return "none";
    case MatchState::Waiting: return "waiting";
    case MatchState::Coasting: return "coasting";
    case MatchState::Matched: return "matched";
    case MatchState::Pending: return "pending";
    case MatchState::Rejected: return "rejected";
    case MatchState::OffMap: return "off-map";
    case MatchState::Flat: return "flat";
    case MatchState::Failed: return "failed";
    case MatchState::MagFault: return "mag-fault";
  }
  return "unknown";
}

const char* match_decision_name(MatchDecision d) {
  switch (d) {
    case MatchDecision::None: return "";
    case MatchDecision::Fix: return "fix";
    case MatchDecision::Reseat: return "reseat";
    case MatchDecision::Pending: return "pending";
    case MatchDecision::Rejected: return "rejected";
    case MatchDecision::Edge: return "edge";
  }
  return "unknown";
}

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

Trajectory read_track_csv(const std::filesystem::path& csv) {
  using Q = Quantity;
  const std::vector<ColumnSpec> schema{{"t", Q::Time}, {"x", Q::Length}, {"y", Q::Length}};
  CsvOptions opt;
  opt.ignore_unknown_columns = true;
  const Table t = read_csv(csv, schema, opt);
  Trajectory out;
  out.t_s.resize(t.rows());
  out.p_n_m.resize(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r) {
    out.t_s[r] = t.at(r, 0);
    out.p_n_m[r] = {t.at(r, 1), t.at(r, 2)};
  }
  return out;
}

void write_track_csv(const std::vector<LocatorEpoch<double>>& epochs, const std::filesystem::path& path,
                     const std::string& mode_name, const std::optional<GeodeticOrigin>& origin, bool overwrite) {
  check_can_write(path, overwrite, OutputKind::kTrackCsv);
  std::ostringstream out;
  out << std::setprecision(10);
  out << "t_s,x_m,y_m,";
  if (origin) out << "lat_deg,lon_deg,";
  out << "heading_deg,heading_sigma_deg,sigma_m,step_scale,mode,motion,match,match_score";
  // A bank of hypotheses adds its state (a single Locator's files keep their columns).
  const bool bank = std::any_of(epochs.begin(), epochs.end(), [](const auto& e) { return e.hypotheses > 0; });
  if (bank) out << ",hypotheses,clusters,converged";
  out << '\n';
  std::optional<GeographicLib::LocalCartesian> enu;
  if (origin) enu.emplace(origin->lat_deg, origin->lon_deg, origin->height_m);
  for (const auto& e : epochs) {
    out << e.t_s << ',' << e.p_n_m.x() << ',' << e.p_n_m.y() << ',';
    if (enu) {
      double lat = 0, lon = 0, h = 0;
      enu->Reverse(e.p_n_m.x(), e.p_n_m.y(), 0.0, lat, lon, h);
      out << std::setprecision(12) << lat << ',' << lon << ',' << std::setprecision(10);
    }
    if (std::isfinite(e.heading_rad) && std::isfinite(e.heading_sigma_rad))  // empty: no heading (a bank's scout)
      out << compass_from_enu_yaw(e.heading_rad) * kRadToDeg<double> << ',' << e.heading_sigma_rad * kRadToDeg<double>;
    else
      out << ',';
    out << ',' << e.sigma_m << ',' << e.step_scale << ',' << mode_name << ',' << motion_name(e.motion) << ','
        << match_state_name(e.match) << ',';
    if (std::isfinite(e.match_score)) out << e.match_score;
    if (bank) out << ',' << e.hypotheses << ',' << e.clusters << ',' << (e.converged ? 1 : 0);
    out << '\n';
  }
  write_file_atomic(path, out.str());
}

void write_match_log_csv(const std::vector<LocatorEvent<double>>& events, const std::filesystem::path& path,
                         bool overwrite) {
  check_can_write(path, overwrite, OutputKind::kMatchLog);
  auto sigma = [](const Eigen::Matrix2d& P) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(0.5 * (P + P.transpose()), Eigen::EigenvaluesOnly);
    return std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
  };
  std::ostringstream out;
  out << std::setprecision(10);
  out << "t_s,status,accepted,fix_x_m,fix_y_m,prior_x_m,prior_y_m,fix_sigma_m,prior_sigma_m,nis,best_score,"
         "second_score,sigma0_uT,dx_m,dy_m,dtheta_deg,ds,candidates,heading_sigma_deg,heading_change_deg,decision,chain,"
         "nis_pose,at_edge,window_m,widened\n";
  for (const auto& e : events) {
    const auto& m = e.match;
    out << e.t_s << ',' << match_status_name(m.status) << ',' << (e.accepted ? 1 : 0) << ',' << e.fix_xy_m.x() << ','
        << e.fix_xy_m.y() << ',' << e.prior_xy_m.x() << ',' << e.prior_xy_m.y() << ',' << sigma(e.R_xy_m2) << ','
        << sigma(e.P_prior_xy_m2) << ',' << e.nis << ',' << m.best_score << ',' << m.second_score << ',' << m.sigma0_uT
        << ',' << m.xi[match::kDx] << ',' << m.xi[match::kDy] << ',' << m.xi[match::kDtheta] * kRadToDeg<double> << ','
        << m.xi[match::kDs] << ',' << m.candidate_count << ',' << e.heading_sigma_rad * kRadToDeg<double> << ','
        << e.heading_change_rad * kRadToDeg<double> << ',' << match_decision_name(e.decision) << ',' << e.chain << ','
        << e.nis_pose << ',' << (e.at_edge ? 1 : 0) << ',' << m.translation_halfwidth_m << ',' << (e.widened ? 1 : 0)
        << '\n';
  }
  write_file_atomic(path, out.str());
}

}  // namespace mfm::io
