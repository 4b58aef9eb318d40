#include "mfm/eval/trajectory_eval.hpp"

#include <algorithm>

#include "mfm/io/csv.hpp"
#include "mfm/io/time_series.hpp"

namespace mfm::eval {

Trajectory read_trajectory(const std::filesystem::path& csv) {
  using Q = io::Quantity;
  const std::vector<io::ColumnSpec> schema{{"t", Q::Time}, {"x", Q::Length}, {"y", Q::Length}};
  io::CsvOptions opt;
  opt.ignore_unknown_columns = true;
  const io::Table t = io::read_csv(csv, schema, opt);
  Trajectory out;
  out.t_s.resize(t.rows());
  out.p_n_m.resize(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r) {
    out.t_s[r] = t.at(r, 0);
    out.p_n_m[r] = {t.at(r, 1), t.at(r, 2)};
  }
  return out;
}

bool position_at(const Trajectory& traj, double t, Eigen::Vector2d* p) {
  if (traj.t_s.empty() || t < traj.t_s.front() || t > traj.t_s.back()) return false;
  const std::size_t k = io::first_at_or_after(traj.t_s, t);
  if (traj.t_s[k] == t || k == 0) {
    *p = traj.p_n_m[k];
    return true;
  }
  const double w = (t - traj.t_s[k - 1]) / (traj.t_s[k] - traj.t_s[k - 1]);
  *p = (1 - w) * traj.p_n_m[k - 1] + w * traj.p_n_m[k];
  return true;
}

PositionErrors errors_vs_truth(const Trajectory& est, const std::vector<io::PoseSample>& truth, double t_start) {
  PositionErrors e;
  for (const auto& s : truth) {
    if (s.t_s < t_start) continue;
    ++e.reference_points;
    Eigen::Vector2d p;
    if (!position_at(est, s.t_s, &p)) continue;
    e.t_s.push_back(s.t_s);
    e.error_m.push_back((p - s.p_n_m.head<2>()).norm());
  }
  return e;
}

PositionErrors errors_vs_landmarks(const Trajectory& est, const std::vector<io::Landmark>& landmarks) {
  PositionErrors e;
  for (const auto& l : landmarks) {
    ++e.reference_points;
    Eigen::Vector2d p;
    if (!position_at(est, l.t_s, &p)) continue;
    e.t_s.push_back(l.t_s);
    e.error_m.push_back((p - l.p_n_m).norm());
  }
  return e;
}

Trajectory trajectory_of(const std::vector<io::PoseSample>& poses) {
  Trajectory t;
  for (const auto& s : poses) {
    t.t_s.push_back(s.t_s);
    t.p_n_m.push_back(s.p_n_m.head<2>());
  }
  return t;
}

}  // namespace mfm::eval
