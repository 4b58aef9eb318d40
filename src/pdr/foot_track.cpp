#include "mfm/pdr/foot_track.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace mfm::pdr {

namespace {

bool is_rotation(const Eigen::Matrix3d& C) {
  return C.allFinite() && (C * C.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-6 &&
         C.determinant() > 0;
}

}  // namespace

FootTrack run_foot_ins(const std::vector<io::ImuSample>& foot_imu, const FootInitialPose& init,
                       const FootInsOptions& options) {
  if (foot_imu.empty()) throw std::invalid_argument("run_foot_ins: the foot IMU stream is empty");
  if (!std::isfinite(init.t_s) || !init.p_n_m.allFinite())
    throw std::invalid_argument("run_foot_ins: the initial time or position is not finite");
  if (!is_rotation(init.C_b_n))
    throw std::invalid_argument("run_foot_ins: the initial attitude C_b_n is not a rotation matrix");
  FootIns<double> ins(options.params);
  if (!ins.params_valid())
    throw std::invalid_argument(
        "run_foot_ins: invalid options (SHOE window 1..32, sigmas and gamma > 0, zupt sigma > 0, zaru sigma >= 0, "
        "max_gap_s > 0, gap speed >= 0, step-scale process noise 0)");
  if (!ins.initialise(init.t_s, init.p_n_m, init.C_b_n, options.initial_sigmas))
    throw std::invalid_argument("run_foot_ins: invalid initial sigmas (each must be finite and >= 0)");

  FootTrack track;
  std::size_t first = 0;
  const double t_min = init.t_s - options.params.max_gap_s;
  while (first < foot_imu.size() && !(foot_imu[first].t_s >= t_min)) ++first;
  track.skipped_before_start = static_cast<long>(first);
  if (first == foot_imu.size())
    throw std::invalid_argument("run_foot_ins: no foot IMU sample at or after the initial time " +
                                std::to_string(init.t_s) + " s (last sample at " +
                                std::to_string(foot_imu.back().t_s) + " s)");
  track.epochs.reserve(foot_imu.size() - first);
  for (std::size_t i = first; i < foot_imu.size(); ++i) {
    const io::ImuSample& s = foot_imu[i];
    const FootInsStep<double> r = ins.push(s.t_s, s.gyro_radps, s.acc_mps2);
    if (r.status == FootInsStatus::InvalidInput) continue;
    FootTrackEpoch e;
    e.t_s = s.t_s;
    e.p_n_m = ins.position();
    e.v_n_mps = ins.velocity();
    e.q_b_n = Eigen::Quaterniond(ins.C_b_n()).normalized();
    e.stance = r.stance;
    e.gap = r.status == FootInsStatus::Gap;
    e.p_sigma_m = ins.position_covariance().diagonal().cwiseMax(0.0).cwiseSqrt();
    if (r.zupt_applied) ++track.zupts_applied;
    track.epochs.push_back(e);
  }
  track.stance_epochs = ins.stance_epochs();
  track.gaps = ins.gaps();
  track.invalid_samples = ins.invalid_samples();
  return track;
}

FootInitialPose initial_pose_from_truth(const io::Recording& rec) {
  if (rec.truth_foot.empty())
    throw std::invalid_argument("initial_pose_from_truth: the recording has no truth_foot (true foot pose) stream");
  const io::PoseSample& s = rec.truth_foot.front();
  FootInitialPose p;
  p.t_s = s.t_s;
  p.p_n_m = s.p_n_m;
  p.C_b_n = s.q_b_n.normalized().toRotationMatrix();
  return p;
}

FootInitialPose initial_pose_at_rest(const std::vector<io::ImuSample>& foot_imu, const Eigen::Vector3d& p_n_m,
                                     double toe_yaw_rad, double still_s) {
  if (foot_imu.empty()) throw std::invalid_argument("initial_pose_at_rest: the foot IMU stream is empty");
  if (!(still_s > 0) || !std::isfinite(still_s) || !std::isfinite(toe_yaw_rad) || !p_n_m.allFinite())
    throw std::invalid_argument("initial_pose_at_rest: still_s must be > 0, yaw and position finite");
  const double t0 = foot_imu.front().t_s;
  Eigen::Vector3d f_mean = Eigen::Vector3d::Zero();
  double w2 = 0;
  std::size_t n = 0;
  double t_last = t0;
  for (const io::ImuSample& s : foot_imu) {
    if (s.t_s > t0 + still_s) break;
    if (!s.acc_mps2.allFinite() || !s.gyro_radps.allFinite()) continue;
    f_mean += s.acc_mps2;
    w2 += s.gyro_radps.squaredNorm();
    t_last = s.t_s;
    ++n;
  }
  if (n == 0) throw std::invalid_argument("initial_pose_at_rest: no finite sample in the still period");
  f_mean /= static_cast<double>(n);
  const double w_rms = std::sqrt(w2 / static_cast<double>(n));
  if (std::abs(f_mean.norm() - kStandardGravity_mps2<double>) > 0.3 || w_rms > 0.05)
    throw std::invalid_argument("initial_pose_at_rest: the foot is not at rest in the first " + std::to_string(still_s) +
                                " s (|mean f| = " + std::to_string(f_mean.norm()) +
                                " m/s^2, gyro RMS = " + std::to_string(w_rms) + " rad/s)");
  FootInitialPose p;
  p.t_s = t_last;
  p.p_n_m = p_n_m;
  if (!foot_attitude_at_rest<double>(f_mean, toe_yaw_rad, &p.C_b_n))
    throw std::invalid_argument("initial_pose_at_rest: the foot attitude is undefined (toe near vertical)");
  return p;
}

}  // namespace mfm::pdr
