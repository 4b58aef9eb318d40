#include "mfm/sim/field_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mfm::sim {

namespace {
constexpr double kMu0Over4Pi_uT = 0.1;  // uT m^3 / (A m^2)
}

Eigen::Vector3d dipole_field(const Eigen::Vector3d& m, const Eigen::Vector3d& d, Eigen::Matrix3d* J) {
  const double r2 = d.squaredNorm();
  const double r = std::sqrt(r2);
  const double inv_r3 = 1.0 / (r2 * r);
  const double inv_r5 = inv_r3 / r2;
  const double md = m.dot(d);
  // B = k (3 (m.d) d / r^5 - m / r^3)
  const Eigen::Vector3d B = kMu0Over4Pi_uT * (3.0 * md * inv_r5 * d - inv_r3 * m);
  if (J) {
    // dB_i/dd_j = k [3 (m_j d_i + (m.d) delta_ij + m_i d_j) / r^5 - 15 (m.d) d_i d_j / r^7]
    const double inv_r7 = inv_r5 / r2;
    *J = kMu0Over4Pi_uT * (3.0 * inv_r5 * (d * m.transpose() + m * d.transpose() + md * Eigen::Matrix3d::Identity()) -
                           15.0 * md * inv_r7 * (d * d.transpose()));
  }
  return B;
}

FieldModel::FieldModel(FieldParams params, std::vector<Dipole> dipoles)
    : params_(std::move(params)), dipoles_(std::move(dipoles)) {
  if (!(params_.taper_end_m > params_.taper_start_m && params_.taper_start_m > 0))
    throw std::invalid_argument("FieldModel: need 0 < taper_start_m < taper_end_m");
  if (dipoles_.empty()) return;
  double x1 = dipoles_[0].p_n_m.x(), y1 = dipoles_[0].p_n_m.y();
  x0_ = x1;
  y0_ = y1;
  for (const auto& d : dipoles_) {
    x0_ = std::min(x0_, d.p_n_m.x());
    y0_ = std::min(y0_, d.p_n_m.y());
    x1 = std::max(x1, d.p_n_m.x());
    y1 = std::max(y1, d.p_n_m.y());
  }
  nx_ = static_cast<int>((x1 - x0_) / cell_m_) + 1;
  ny_ = static_cast<int>((y1 - y0_) / cell_m_) + 1;
  bins_.assign(static_cast<std::size_t>(nx_ * ny_), {});
  for (std::size_t i = 0; i < dipoles_.size(); ++i) {
    const int ix = static_cast<int>((dipoles_[i].p_n_m.x() - x0_) / cell_m_);
    const int iy = static_cast<int>((dipoles_[i].p_n_m.y() - y0_) / cell_m_);
    bins_[static_cast<std::size_t>(iy * nx_ + ix)].push_back(static_cast<int>(i));
  }
}

Eigen::Vector3d FieldModel::field(const Eigen::Vector3d& r, Eigen::Matrix3d* dB_dr) const {
  Eigen::Vector3d B = params_.earth_n_uT + params_.building_n_uT;
  if (dB_dr) dB_dr->setZero();
  if (dipoles_.empty()) return B;
  const double r1 = params_.taper_start_m, r2 = params_.taper_end_m, w = r2 - r1;
  const int reach = static_cast<int>(std::ceil(r2 / cell_m_));
  const int cx = static_cast<int>(std::floor((r.x() - x0_) / cell_m_));
  const int cy = static_cast<int>(std::floor((r.y() - y0_) / cell_m_));
  Eigen::Matrix3d J;
  for (int iy = std::max(0, cy - reach); iy <= std::min(ny_ - 1, cy + reach); ++iy)
    for (int ix = std::max(0, cx - reach); ix <= std::min(nx_ - 1, cx + reach); ++ix)
      for (int k : bins_[static_cast<std::size_t>(iy * nx_ + ix)]) {
        const Dipole& dp = dipoles_[static_cast<std::size_t>(k)];
        const Eigen::Vector3d d = r - dp.p_n_m;
        const double dist = d.norm();
        if (dist >= r2) continue;
        const Eigen::Vector3d b = dipole_field(dp.m_Am2, d, dB_dr ? &J : nullptr);
        if (dist <= r1) {
          B += b;
          if (dB_dr) *dB_dr += J;
          continue;
        }
        // Quintic smoothstep taper: 1 at r1, 0 at r2, C2 at both ends.
        const double t = (dist - r1) / w;
        const double s = 1.0 - t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
        B += s * b;
        if (dB_dr) {
          const double ds_dt = -30.0 * t * t * (1.0 - t) * (1.0 - t);
          const Eigen::Vector3d ds_dr = (ds_dt / w / dist) * d;
          *dB_dr += s * J + b * ds_dr.transpose();
        }
      }
  return B;
}

}  // namespace mfm::sim
