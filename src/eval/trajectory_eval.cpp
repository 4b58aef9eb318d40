#include "mfm/eval/trajectory_eval.hpp"

#include <algorithm>
#include <stdexcept>

#include "mfm/io/time_series.hpp"

namespace mfm::eval {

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

PositionErrors errors_vs_reference(const Trajectory& est, const io::Recording& rec, const std::string& reference,
                                   double t_start_s, const std::string& rec_label, const std::string& traj_label,
                                   std::string* used) {
  if (reference != "auto" && reference != "truth" && reference != "landmarks")
    throw std::invalid_argument("reference '" + reference + "': give truth, landmarks or auto");
  const std::string ref = reference != "auto" ? reference : rec.truth.empty() ? "landmarks" : "truth";
  if (ref == "truth" && rec.truth.empty()) throw std::runtime_error(rec_label + ": no truth.csv (use --reference landmarks)");
  if (ref == "landmarks" && rec.landmarks.empty()) throw std::runtime_error(rec_label + ": no landmarks.csv");
  PositionErrors e = ref == "truth" ? errors_vs_truth(est, rec.truth, t_start_s) : errors_vs_landmarks(est, rec.landmarks);
  if (e.error_m.empty()) throw std::runtime_error(traj_label + ": no " + ref + " point inside the trajectory's time span");
  if (used != nullptr) *used = ref;
  return e;
}

}  // namespace mfm::eval
