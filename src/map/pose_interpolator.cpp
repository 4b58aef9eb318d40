#include "mfm/map/pose_interpolator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "mfm/io/time_series.hpp"

namespace mfm::map {

namespace {
bool finite_pose(const io::PoseSample& p) {
  return std::isfinite(p.t_s) && p.p_n_m.allFinite() && p.q_b_n.coeffs().allFinite();
}
}  // namespace

PoseInterpolator::PoseInterpolator(const std::vector<io::PoseSample>& poses, double max_gap_s)
    : poses_(poses), max_gap_s_(max_gap_s) {
  if (!(max_gap_s > 0) || !std::isfinite(max_gap_s))
    throw std::invalid_argument("pose interpolation: the largest pose gap must be positive and finite");
  if (poses.size() < 2) throw std::invalid_argument("pose interpolation: fewer than two poses");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!finite_pose(poses[i]))
      throw std::invalid_argument("pose interpolation: pose " + std::to_string(i) + " is not finite");
    if (i > 0 && !(poses[i].t_s > poses[i - 1].t_s))
      throw std::invalid_argument("pose interpolation: pose " + std::to_string(i) + ": time does not increase");
  }
}

PoseInterpolator::Status PoseInterpolator::at(double t_s, Eigen::Vector3d* p_n_m, Eigen::Quaterniond* q_b_n) const {
  if (!(t_s >= poses_.front().t_s && t_s <= poses_.back().t_s)) return Status::kOutsideSpan;
  // First pose later than t: the interval is [k - 1, k].
  const std::size_t k = std::min(io::first_after(poses_, t_s), poses_.size() - 1);
  const io::PoseSample& a = poses_[k - 1];
  const io::PoseSample& b = poses_[k];
  if (t_s == a.t_s || t_s == b.t_s) {
    const io::PoseSample& e = t_s == a.t_s ? a : b;
    *p_n_m = e.p_n_m;
    *q_b_n = e.q_b_n.normalized();
    return Status::kOk;
  }
  if (b.t_s - a.t_s > max_gap_s_) return Status::kInGap;
  const double w = (t_s - a.t_s) / (b.t_s - a.t_s);
  *p_n_m = (1 - w) * a.p_n_m + w * b.p_n_m;
  *q_b_n = a.q_b_n.normalized().slerp(w, b.q_b_n.normalized()).normalized();
  return Status::kOk;
}

}  // namespace mfm::map
