#include "mfm/map/pdr_smoother.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "mfm/frames.hpp"
#include "mfm/io/time_series.hpp"

namespace mfm::map {
namespace {

/// Scale of the second pass's Cauchy loss, in landmark sigmas (times landmark_huber).
constexpr double kCauchySigmas = 2.0;

/// PDR displacement k -> k+1, turned by dpsi_k and scaled by (1 + ds_k).
struct PdrFactor {
  PdrFactor(const Eigen::Vector2d& d, double sigma) : d_(d), inv_sigma_(1.0 / sigma) {}
  template <class T>
  bool operator()(const T* xa, const T* xb, const T* c, T* r) const {
    using std::cos;
    using std::sin;
    const T cs = cos(c[0]), sn = sin(c[0]), s = T(1) + c[1];
    const T dx = s * (cs * T(d_.x()) - sn * T(d_.y()));
    const T dy = s * (sn * T(d_.x()) + cs * T(d_.y()));
    r[0] = (xb[0] - xa[0] - dx) * T(inv_sigma_);
    r[1] = (xb[1] - xa[1] - dy) * T(inv_sigma_);
    return true;
  }
  Eigen::Vector2d d_;
  double inv_sigma_;
};

/// Random walk of the correction (dpsi, ds) between consecutive nodes.
struct RandomWalkFactor {
  RandomWalkFactor(double sig_psi, double sig_s) : ip_(1.0 / sig_psi), is_(1.0 / sig_s) {}
  template <class T>
  bool operator()(const T* ca, const T* cb, T* r) const {
    r[0] = (cb[0] - ca[0]) * T(ip_);
    r[1] = (cb[1] - ca[1]) * T(is_);
    return true;
  }
  double ip_, is_;
};

/// Prior on a correction.
struct CorrectionPrior {
  CorrectionPrior(const Eigen::Vector2d& c0, double sig_psi, double sig_s) : c0_(c0), ip_(1.0 / sig_psi), is_(1.0 / sig_s) {}
  template <class T>
  bool operator()(const T* c, T* r) const {
    r[0] = (c[0] - T(c0_.x())) * T(ip_);
    r[1] = (c[1] - T(c0_.y())) * T(is_);
    return true;
  }
  Eigen::Vector2d c0_;
  double ip_, is_;
};

/// Landmark: the position interpolated between two nodes at the landmark's time.
struct LandmarkFactor {
  LandmarkFactor(const Eigen::Vector2d& l, double w, double sigma) : l_(l), w_(w), inv_sigma_(1.0 / sigma) {}
  template <class T>
  bool operator()(const T* xa, const T* xb, T* r) const {
    for (int i = 0; i < 2; ++i) r[i] = (T(1.0 - w_) * xa[i] + T(w_) * xb[i] - T(l_[i])) * T(inv_sigma_);
    return true;
  }
  Eigen::Vector2d l_;
  double w_, inv_sigma_;
};

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void check_options(const PdrSmootherOptions& o) {
  auto pos = [](double v, const char* what) {
    if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument(std::string("pdr smoother: ") + what + " must be positive");
  };
  if (o.decimation < 1) throw std::invalid_argument("pdr smoother: decimation must be >= 1");
  pos(o.pdr_sigma_m_per_sqrt_s, "the PDR sigma");
  pos(o.heading_rw_rad_per_sqrt_s, "the heading random walk");
  pos(o.scale_rw_per_sqrt_s, "the scale random walk");
  pos(o.heading_prior_sigma_rad, "the heading prior sigma");
  pos(o.scale_prior_sigma, "the scale prior sigma");
  pos(o.landmark_sigma_m, "the landmark sigma");
  pos(o.landmark_huber, "the landmark Huber scale");
  pos(o.flag_sigmas, "the flag threshold");
  if (!(o.landmark_time_tolerance_s >= 0)) throw std::invalid_argument("pdr smoother: the landmark time tolerance must be >= 0");
  if (o.max_iterations < 1) throw std::invalid_argument("pdr smoother: max_iterations must be >= 1");
}

}  // namespace

SmoothedTrack smooth_pdr(const pdr::PdrTrack& track, const std::vector<io::Landmark>& landmarks_in,
                         const PdrSmootherOptions& o) {
  check_options(o);
  if (landmarks_in.size() < 2)
    throw std::invalid_argument("pdr smoother: " + std::to_string(landmarks_in.size()) +
                                " landmark(s); at least 2 are needed");
  // Nodes: every decimation-th epoch and the last one.
  std::vector<const pdr::TrackEpoch*> nodes;
  for (std::size_t i = 0; i < track.epochs.size(); i += o.decimation) nodes.push_back(&track.epochs[i]);
  if (!track.epochs.empty() && nodes.back() != &track.epochs.back()) nodes.push_back(&track.epochs.back());
  if (nodes.size() < 2) throw std::invalid_argument("pdr smoother: the PDR track has fewer than 2 epochs");
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const auto& e = *nodes[k];
    if (!std::isfinite(e.t_s) || !e.p_n_m.allFinite() || !std::isfinite(e.heading_rad) || !e.C_b_n.allFinite())
      throw std::invalid_argument("pdr smoother: PDR epoch at t = " + num(e.t_s) + " s is not finite");
    if (k > 0 && !(e.t_s > nodes[k - 1]->t_s))
      throw std::invalid_argument("pdr smoother: PDR epoch times do not increase at t = " + num(e.t_s) + " s");
  }
  const double t0 = nodes.front()->t_s, t1 = nodes.back()->t_s;
  const std::size_t n = nodes.size();

  // Landmarks in time order, on the track.
  std::vector<std::size_t> order(landmarks_in.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return landmarks_in[a].t_s < landmarks_in[b].t_s; });
  struct Lm {
    std::size_t index;
    double t;
    Eigen::Vector2d p;
    std::size_t a;
    double w;
  };
  std::vector<Lm> lms;
  for (std::size_t i : order) {
    const io::Landmark& l = landmarks_in[i];
    if (!std::isfinite(l.t_s) || !l.p_n_m.allFinite())
      throw std::invalid_argument("pdr smoother: landmark " + std::to_string(i) + " is not finite");
    if (l.t_s < t0 - o.landmark_time_tolerance_s || l.t_s > t1 + o.landmark_time_tolerance_s)
      throw std::invalid_argument("pdr smoother: landmark " + std::to_string(i) + " at t = " + num(l.t_s) +
                                  " s is outside the PDR track (" + num(t0) + " .. " + num(t1) + " s)");
    const double t = std::clamp(l.t_s, t0, t1);
    std::size_t b = std::min(io::first_after(nodes, t), n - 1);
    if (b == 0) b = 1;
    const std::size_t a = b - 1;
    const double w = std::clamp((t - nodes[a]->t_s) / (nodes[b]->t_s - nodes[a]->t_s), 0.0, 1.0);
    lms.push_back({i, t, l.p_n_m, a, w});
  }
  auto pdr_at = [&](const Lm& l) -> Eigen::Vector2d {
    return (1 - l.w) * nodes[l.a]->p_n_m.head<2>() + l.w * nodes[l.a + 1]->p_n_m.head<2>();
  };

  // Initial values: similarity (rotation + scale about the first landmark) fit of the PDR at the
  // landmark times to the landmarks; the translation keeps the first landmark.
  const Eigen::Vector2d L0 = lms.front().p, P0 = pdr_at(lms.front());
  double sxx = 0, sxy = 0, spp = 0;  // sum of dot, cross, |pdr|^2
  for (const Lm& l : lms) {
    const Eigen::Vector2d u = pdr_at(l) - P0, v = l.p - L0;
    sxx += u.dot(v);
    sxy += u.x() * v.y() - u.y() * v.x();
    spp += u.squaredNorm();
  }
  double psi_init = 0, scale_init = 1;
  if (spp > 1.0 && std::hypot(sxx, sxy) > 1e-9) {
    psi_init = std::atan2(sxy, sxx);
    scale_init = std::clamp(std::hypot(sxx, sxy) / spp, 0.5, 2.0);
  }
  const Eigen::Rotation2Dd R0(psi_init);

  std::vector<Eigen::Vector2d> x(n);
  std::vector<Eigen::Vector2d> c(n, Eigen::Vector2d(psi_init, scale_init - 1));
  for (std::size_t k = 0; k < n; ++k) x[k] = L0 + scale_init * (R0 * (nodes[k]->p_n_m.head<2>() - P0));
  // Then per landmark segment: the PDR between two consecutive landmarks turned and scaled onto them
  // (the previous segment's heading and scale where either displacement is short), its closure error
  // spread over the segment in time; after the last landmark the last segment's correction.
  {
    double psi = psi_init, scale = scale_init;
    std::size_t k = 0;
    while (k < n && nodes[k]->t_s < lms.front().t) ++k;
    for (std::size_t j = 0; j + 1 < lms.size(); ++j) {
      const Lm& A = lms[j];
      const Lm& B = lms[j + 1];
      const Eigen::Vector2d u = pdr_at(B) - pdr_at(A), v = B.p - A.p;
      if (u.norm() > 2.0 && v.norm() > 2.0) {
        psi += wrap_pi(std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v)) - psi);  // continuous
        scale = std::clamp(v.norm() / u.norm(), 0.5, 2.0);
      }
      const Eigen::Rotation2Dd R(psi);
      const Eigen::Vector2d closure = v - scale * (R * u);
      const double span = std::max(B.t - A.t, 1e-9);
      for (; k < n && nodes[k]->t_s < B.t; ++k) {
        x[k] = A.p + scale * (R * (nodes[k]->p_n_m.head<2>() - pdr_at(A))) + closure * ((nodes[k]->t_s - A.t) / span);
        c[k] = Eigen::Vector2d(psi, scale - 1);
      }
    }
    const Eigen::Rotation2Dd R(psi);
    for (; k < n; ++k) {
      x[k] = lms.back().p + scale * (R * (nodes[k]->p_n_m.head<2>() - pdr_at(lms.back())));
      c[k] = Eigen::Vector2d(psi, scale - 1);
    }
  }

  ceres::Problem problem;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double dt = nodes[k + 1]->t_s - nodes[k]->t_s;
    const Eigen::Vector2d d = nodes[k + 1]->p_n_m.head<2>() - nodes[k]->p_n_m.head<2>();
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PdrFactor, 2, 2, 2, 2>(
                                 new PdrFactor(d, o.pdr_sigma_m_per_sqrt_s * std::sqrt(dt))),
                             nullptr, x[k].data(), x[k + 1].data(), c[k].data());
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RandomWalkFactor, 2, 2, 2>(new RandomWalkFactor(
                                 o.heading_rw_rad_per_sqrt_s * std::sqrt(dt), o.scale_rw_per_sqrt_s * std::sqrt(dt))),
                             nullptr, c[k].data(), c[k + 1].data());
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CorrectionPrior, 2, 2>(new CorrectionPrior(
                               Eigen::Vector2d(psi_init, scale_init - 1), o.heading_prior_sigma_rad, o.scale_prior_sigma)),
                           nullptr, c[0].data());
  std::vector<ceres::LossFunctionWrapper*> losses;  // owned by the problem
  for (const Lm& l : lms) {
    losses.push_back(new ceres::LossFunctionWrapper(new ceres::HuberLoss(o.landmark_huber), ceres::TAKE_OWNERSHIP));
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LandmarkFactor, 2, 2, 2>(
                                 new LandmarkFactor(l.p, l.w, o.landmark_sigma_m)),
                             losses.back(), x[l.a].data(), x[l.a + 1].data());
  }

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  SmoothedTrack out;
  const auto tic = std::chrono::steady_clock::now();
  // Pass 1: Huber (convex in the residual) from the initial values; pass 2: Cauchy (redescending,
  // scale kCauchySigmas) from there, so a landmark that does not fit stops pulling the track.
  ceres::Solve(so, &problem, &summary);
  out.iterations = static_cast<int>(summary.iterations.size());
  for (ceres::LossFunctionWrapper* loss : losses)
    loss->Reset(new ceres::CauchyLoss(kCauchySigmas * o.landmark_huber), ceres::TAKE_OWNERSHIP);
  ceres::Solve(so, &problem, &summary);
  out.iterations += static_cast<int>(summary.iterations.size());
  out.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tic).count();
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.initial_heading_rad = psi_init;
  out.initial_scale = scale_init;

  // Covariance of the position and correction blocks.
  std::vector<Eigen::Matrix2d> Px(n, Eigen::Matrix2d::Constant(std::numeric_limits<double>::quiet_NaN()));
  std::vector<double> var_psi(n, std::numeric_limits<double>::quiet_NaN());
  if (o.compute_covariance) {
    const auto tc = std::chrono::steady_clock::now();
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::SPARSE_QR;
    co.num_threads = 1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks;
    blocks.reserve(2 * n);
    for (std::size_t k = 0; k < n; ++k) {
      blocks.emplace_back(x[k].data(), x[k].data());
      blocks.emplace_back(c[k].data(), c[k].data());
    }
    if (cov.Compute(blocks, &problem)) {
      out.covariance_ok = true;
      for (std::size_t k = 0; k < n; ++k) {
        double m[4], mc[4];
        cov.GetCovarianceBlock(x[k].data(), x[k].data(), m);
        cov.GetCovarianceBlock(c[k].data(), c[k].data(), mc);
        Px[k] << m[0], m[1], m[2], m[3];
        var_psi[k] = mc[0];
      }
    }
    out.covariance_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
  }

  out.epochs.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const pdr::TrackEpoch& e = *nodes[k];
    SmoothedEpoch& s = out.epochs[k];
    s.t_s = e.t_s;
    s.p_n_m = Eigen::Vector3d(x[k].x(), x[k].y(), e.p_n_m.z());
    s.dpsi_rad = c[k].x();
    s.ds = c[k].y();
    s.heading_rad = wrap_pi(e.heading_rad + s.dpsi_rad);
    const Eigen::Matrix3d C = Eigen::AngleAxisd(s.dpsi_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix() * e.C_b_n;
    s.q_b_n = Eigen::Quaterniond(C).normalized();
    s.P_xy_m2 = Px[k];
    if (out.covariance_ok) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(Px[k], Eigen::EigenvaluesOnly);
      s.sigma_m = std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
      s.heading_sigma_rad = std::sqrt(std::max(0.0, var_psi[k]));
    }
  }

  double se = 0, se_ok = 0;
  std::size_t n_ok = 0;
  for (const Lm& l : lms) {
    LandmarkFit f;
    f.index = l.index;
    f.t_s = landmarks_in[l.index].t_s;
    f.p_n_m = l.p;
    f.residual_m = (1 - l.w) * x[l.a] + l.w * x[l.a + 1] - l.p;
    f.flagged = f.residual_m.norm() > o.flag_sigmas * o.landmark_sigma_m;
    se += f.residual_m.squaredNorm();
    if (f.flagged) {
      out.flagged.push_back(l.index);
    } else {
      se_ok += f.residual_m.squaredNorm();
      ++n_ok;
    }
    out.landmarks.push_back(f);
  }
  out.rms_residual_m = std::sqrt(se / double(lms.size()));
  out.rms_residual_unflagged_m = n_ok ? std::sqrt(se_ok / double(n_ok)) : 0.0;
  std::sort(out.flagged.begin(), out.flagged.end());
  std::sort(out.landmarks.begin(), out.landmarks.end(),
            [](const LandmarkFit& a, const LandmarkFit& b) { return a.index < b.index; });  // input order
  return out;
}

SmoothedTrack smooth_recording(const io::Recording& rec, const PdrSmootherOptions& options,
                               pdr::PdrRunOptions pdr_options) {
  if (rec.landmarks.size() < 2)
    throw std::invalid_argument(std::to_string(rec.landmarks.size()) +
                                " landmark(s) in the recording (landmarks.csv); the landmark smoother needs at least 2");
  const auto first = std::min_element(rec.landmarks.begin(), rec.landmarks.end(),
                                      [](const io::Landmark& a, const io::Landmark& b) { return a.t_s < b.t_s; });
  pdr_options.start_time_s = first->t_s;
  pdr_options.start_xy_m = first->p_n_m;
  const pdr::PdrTrack track = pdr::run_pdr(rec, pdr_options);
  return smooth_pdr(track, rec.landmarks, options);
}

std::vector<io::PoseSample> smoothed_poses(const SmoothedTrack& track) {
  std::vector<io::PoseSample> poses;
  poses.reserve(track.epochs.size());
  for (const SmoothedEpoch& e : track.epochs) poses.push_back({e.t_s, e.p_n_m, e.q_b_n});
  return poses;
}

}  // namespace mfm::map
