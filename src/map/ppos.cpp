#include "mfm/map/ppos.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "mfm/frames.hpp"
#include "mfm/io/time_series.hpp"

namespace mfm::map {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A stance epoch of the foot track, before smoothing (foot INS frame: toe yaw 0 at the start).
struct RawNode {
  double t_s = 0;
  Eigen::Vector2d p_ins = Eigen::Vector2d::Zero();
  double toe_yaw_ins = 0;
  double gap_before_s = 0;  ///< total length of the foot track's gaps since the previous node
};

template <class T>
Eigen::Matrix<T, 2, 1> rotate(const T& a, const Eigen::Matrix<T, 2, 1>& v) {
  using std::cos;
  using std::sin;
  const T c = cos(a), s = sin(a);
  return Eigen::Matrix<T, 2, 1>(c * v.x() - s * v.y(), s * v.x() + c * v.y());
}

/// Stride: (p1 - p0) - R((th0 + th1) / 2) d_ins, whitened.
struct StrideFactor {
  Eigen::Vector2d d_ins;
  double inv_sigma;
  template <class T>
  bool operator()(const T* n0, const T* n1, T* r) const {
    const T th = (n0[2] + n1[2]) * T(0.5);
    const Eigen::Matrix<T, 2, 1> d = rotate<T>(th, d_ins.cast<T>());
    r[0] = (n1[0] - n0[0] - d.x()) * T(inv_sigma);
    r[1] = (n1[1] - n0[1] - d.y()) * T(inv_sigma);
    return true;
  }
};

/// Random walk of the heading correction.
struct HeadingWalkFactor {
  double inv_sigma;
  template <class T>
  bool operator()(const T* n0, const T* n1, T* r) const {
    r[0] = (n1[2] - n0[2]) * T(inv_sigma);
    return true;
  }
};

/// Phone position at a node: foot position + R(walking direction) lever.
template <class T>
Eigen::Matrix<T, 2, 1> phone_at(const T* n, double dir_ins, const T* lever) {
  const Eigen::Matrix<T, 2, 1> L(lever[0], lever[1]);
  return Eigen::Matrix<T, 2, 1>(n[0], n[1]) + rotate<T>(n[2] + T(dir_ins), L);
}

/// Control point between nodes a and b (weight w of b): the interpolated phone position minus the point.
struct ControlFactor {
  double w, dir_a, dir_b;
  Eigen::Vector2d c;
  double inv_sigma;
  template <class T>
  bool operator()(const T* na, const T* nb, const T* lever, T* r) const {
    const Eigen::Matrix<T, 2, 1> p =
        phone_at<T>(na, dir_a, lever) * T(1 - w) + phone_at<T>(nb, dir_b, lever) * T(w);
    r[0] = (p.x() - T(c.x())) * T(inv_sigma);
    r[1] = (p.y() - T(c.y())) * T(inv_sigma);
    return true;
  }
};

struct LeverPrior {
  Eigen::Vector2d mean;
  double inv_sigma;
  template <class T>
  bool operator()(const T* lever, T* r) const {
    r[0] = (lever[0] - T(mean.x())) * T(inv_sigma);
    r[1] = (lever[1] - T(mean.y())) * T(inv_sigma);
    return true;
  }
};

/// Index of the last node with t <= t_s (0 if none), for an interval [k, k + 1].
std::size_t interval_of(const std::vector<double>& t, double t_s) {
  const std::size_t after = io::first_after(t, t_s);
  if (after == 0) return 0;
  return std::min(after - 1, t.size() - 2);
}

/// The foot INS position at time t (linear between epochs; clamped at the ends).
Eigen::Vector2d foot_ins_at(const pdr::FootTrack& track, double t) {
  const auto& e = track.epochs;
  const std::size_t i = io::first_at_or_after(e, t);
  if (i == 0) return e.front().p_n_m.head<2>();
  if (i == e.size()) return e.back().p_n_m.head<2>();
  const auto& b = e[i];
  const auto& a = e[i - 1];
  const double w = (t - a.t_s) / (b.t_s - a.t_s);
  return ((1 - w) * a.p_n_m + w * b.p_n_m).head<2>();
}

std::vector<RawNode> stance_nodes(const pdr::FootTrack& track, const PposOptions& o) {
  std::vector<RawNode> nodes;
  const auto& e = track.epochs;
  double gap_acc = 0;
  auto add = [&](std::size_t i) {
    RawNode n;
    n.t_s = e[i].t_s;
    n.p_ins = e[i].p_n_m.head<2>();
    double yaw = 0;
    if (!foot_toe_yaw<double>(e[i].q_b_n.toRotationMatrix(), &yaw)) yaw = nodes.empty() ? 0.0 : nodes.back().toe_yaw_ins;
    n.toe_yaw_ins = yaw;
    n.gap_before_s = gap_acc;
    gap_acc = 0;
    if (nodes.empty() || n.t_s > nodes.back().t_s) nodes.push_back(n);
  };
  std::size_t i = 0;
  while (i < e.size()) {
    if (i > 0 && e[i].gap) gap_acc += e[i].t_s - e[i - 1].t_s;
    if (!e[i].stance) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < e.size() && e[j + 1].stance && !e[j + 1].gap) ++j;
    const double dur = e[j].t_s - e[i].t_s;
    if (dur >= o.min_stance_s) {
      if (dur > o.long_stance_s) {
        add(i);
        add((i + j) / 2);
        add(j);
      } else {
        add((i + j) / 2);
      }
    }
    for (std::size_t k = i + 1; k <= j; ++k)
      if (e[k].gap) gap_acc += e[k].t_s - e[k - 1].t_s;
    i = j + 1;
  }
  return nodes;
}

double circ_mean(double s, double c) { return std::atan2(s, c); }

}  // namespace

long PposResult::flagged_control_points() const {
  return static_cast<long>(std::count_if(control_points.begin(), control_points.end(),
                                         [](const PposControlPoint& c) { return c.flagged; }));
}

PposResult ppos_poses(const io::Recording& rec, const PposOptions& o, const std::string& name) {
  if (!(o.stride_sigma_m > 0) || !(o.stride_sigma_rel >= 0) || !(o.heading_walk_radprs > 0) || !(o.control_sigma_m > 0) ||
      !(o.flag_sigmas > 0) || !(o.lever_prior_sigma_m > 0) || !(o.heading_window_s > 0) || !(o.output_rate_hz > 0) ||
      !(o.min_stance_s >= 0) || !(o.long_stance_s > o.min_stance_s) || o.max_iterations < 1 ||
      !o.lever_prior_m.allFinite())
    throw std::invalid_argument("P-POS: invalid options (sigmas, window and rate must be > 0)");
  if (rec.foot_imu.empty())
    throw std::runtime_error(name + ": no foot IMU (foot_imu.csv) for the P-POS (foot) poses");
  if (rec.landmarks.size() < 2)
    throw std::runtime_error(name + ": P-POS (foot) poses need at least 2 control points (landmarks.csv), the recording has " +
                             std::to_string(rec.landmarks.size()));

  // Foot INS from rest, toe yaw 0 at the origin: the smoother's heading correction and the control
  // points place it (a rotation about the vertical commutes with the mechanisation: no Earth rate).
  pdr::FootTrack track;
  try {
    const pdr::FootInitialPose init = pdr::initial_pose_at_rest(rec.foot_imu, Eigen::Vector3d::Zero(), 0.0, o.still_s);
    track = pdr::run_foot_ins(rec.foot_imu, init, o.foot);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(name + ": foot INS: " + e.what());
  }
  std::vector<RawNode> raw = stance_nodes(track, o);
  if (raw.size() < 2) throw std::runtime_error(name + ": the foot INS found fewer than two stance phases");
  std::vector<double> tn(raw.size());
  for (std::size_t k = 0; k < raw.size(); ++k) tn[k] = raw[k].t_s;

  // Control points within the track.
  std::vector<io::Landmark> cps;
  for (const io::Landmark& l : rec.landmarks)
    if (l.t_s >= tn.front() - 2.0 && l.t_s <= tn.back() + 2.0 && l.p_n_m.allFinite()) cps.push_back(l);
  std::sort(cps.begin(), cps.end(), [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
  if (cps.size() < 2)
    throw std::runtime_error(name + ": P-POS (foot) poses need at least 2 control points within the foot track (" +
                             std::to_string(cps.size()) + " of " + std::to_string(rec.landmarks.size()) + ")");

  // Toe-out: mean stride direction minus toe yaw over strides longer than 0.3 m.
  double so = 0, co = 0;
  for (std::size_t k = 0; k + 1 < raw.size(); ++k) {
    const Eigen::Vector2d d = raw[k + 1].p_ins - raw[k].p_ins;
    if (d.norm() < 0.3 || raw[k + 1].gap_before_s > 0) continue;
    const double toe = std::atan2(std::sin(raw[k].toe_yaw_ins) + std::sin(raw[k + 1].toe_yaw_ins),
                                  std::cos(raw[k].toe_yaw_ins) + std::cos(raw[k + 1].toe_yaw_ins));
    const double dd = wrap_pi(std::atan2(d.y(), d.x()) - toe);
    so += std::sin(dd);
    co += std::cos(dd);
  }
  PposResult res;
  res.toe_out_rad = (so == 0 && co == 0) ? 0.0 : circ_mean(so, co);
  std::vector<double> dir_ins(raw.size());
  for (std::size_t k = 0; k < raw.size(); ++k) dir_ins[k] = wrap_pi(raw[k].toe_yaw_ins + res.toe_out_rad);

  // Initial heading and offset from the first two control points at least 2 m apart.
  std::size_t j1 = 1;
  while (j1 + 1 < cps.size() && (cps[j1].p_n_m - cps[0].p_n_m).norm() < 2.0) ++j1;
  const Eigen::Vector2d d_ins = foot_ins_at(track, cps[j1].t_s) - foot_ins_at(track, cps[0].t_s);
  const Eigen::Vector2d d_cp = cps[j1].p_n_m - cps[0].p_n_m;
  const double theta0 = d_ins.norm() > 0.5 ? wrap_pi(std::atan2(d_cp.y(), d_cp.x()) - std::atan2(d_ins.y(), d_ins.x())) : 0.0;
  const Eigen::Vector2d p_ins0 = foot_ins_at(track, cps[0].t_s);

  // Unknowns.
  std::vector<std::array<double, 3>> x(raw.size());
  for (std::size_t k = 0; k < raw.size(); ++k) {
    const Eigen::Vector2d p = cps[0].p_n_m + rotate<double>(theta0, Eigen::Vector2d(raw[k].p_ins - p_ins0));
    x[k] = {p.x(), p.y(), theta0};
  }
  std::array<double, 2> lever{o.lever_prior_m.x(), o.lever_prior_m.y()};

  ceres::Problem problem;
  for (std::size_t k = 0; k < raw.size(); ++k) problem.AddParameterBlock(x[k].data(), 3);
  problem.AddParameterBlock(lever.data(), 2);
  const double gap_speed = o.foot.params.gap_speed_mps;
  for (std::size_t k = 0; k + 1 < raw.size(); ++k) {
    const Eigen::Vector2d d = raw[k + 1].p_ins - raw[k].p_ins;
    const double sig_d = std::hypot(o.stride_sigma_m + o.stride_sigma_rel * d.norm(), gap_speed * raw[k + 1].gap_before_s);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StrideFactor, 2, 3, 3>(new StrideFactor{d, 1.0 / sig_d}),
                             nullptr, x[k].data(), x[k + 1].data());
    const double dt = std::max(1e-3, raw[k + 1].t_s - raw[k].t_s);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<HeadingWalkFactor, 1, 3, 3>(
                                 new HeadingWalkFactor{1.0 / (o.heading_walk_radprs * std::sqrt(dt))}),
                             nullptr, x[k].data(), x[k + 1].data());
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LeverPrior, 2, 2>(
                               new LeverPrior{o.lever_prior_m, 1.0 / o.lever_prior_sigma_m}),
                           nullptr, lever.data());
  if (!o.estimate_lever_arm) problem.SetParameterBlockConstant(lever.data());
  struct CpRef {
    std::size_t a;
    double w;
  };
  std::vector<CpRef> cp_ref;
  for (const io::Landmark& l : cps) {
    const std::size_t a = interval_of(tn, l.t_s);
    const double w = std::clamp((l.t_s - tn[a]) / (tn[a + 1] - tn[a]), 0.0, 1.0);
    cp_ref.push_back({a, w});
    // Cauchy loss with scale 2 sigma (in whitened units: s = |r|^2 / sigma^2).
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ControlFactor, 2, 3, 3, 2>(
                                 new ControlFactor{w, dir_ins[a], dir_ins[a + 1], l.p_n_m, 1.0 / o.control_sigma_m}),
                             new ceres::CauchyLoss(2.0), x[a].data(), x[a + 1].data(), lever.data());
  }

  ceres::Solver::Options so_opt;
  so_opt.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  if (!ceres::IsSparseLinearAlgebraLibraryTypeAvailable(so_opt.sparse_linear_algebra_library_type))
    so_opt.linear_solver_type = ceres::DENSE_QR;
  so_opt.max_num_iterations = o.max_iterations;
  so_opt.num_threads = 1;
  so_opt.logging_type = ceres::SILENT;
  so_opt.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so_opt, &problem, &summary);
  if (!summary.IsSolutionUsable())
    throw std::runtime_error(name + ": the P-POS smoother failed: " + summary.BriefReport());
  res.iterations = static_cast<int>(summary.iterations.size());
  res.initial_cost = summary.initial_cost;
  res.final_cost = summary.final_cost;
  res.lever_m = Eigen::Vector2d(lever[0], lever[1]);

  // Sigmas.
  std::vector<Eigen::Matrix3d> Pn(raw.size(), Eigen::Matrix3d::Constant(kNaN));
  Eigen::Matrix2d Pl = Eigen::Matrix2d::Constant(kNaN);
  {
    ceres::Covariance::Options copt;
    copt.num_threads = 1;
    ceres::Covariance cov(copt);
    std::vector<std::pair<const double*, const double*>> blocks;
    for (auto& n : x) blocks.emplace_back(n.data(), n.data());
    if (o.estimate_lever_arm) blocks.emplace_back(lever.data(), lever.data());
    if (cov.Compute(blocks, &problem)) {
      res.covariance_ok = true;
      for (std::size_t k = 0; k < raw.size(); ++k) cov.GetCovarianceBlock(x[k].data(), x[k].data(), Pn[k].data());
      if (o.estimate_lever_arm) cov.GetCovarianceBlock(lever.data(), lever.data(), Pl.data());
      else Pl.setZero();
    }
  }
  res.lever_sigma_m = Pl.diagonal().cwiseMax(0.0).cwiseSqrt();

  // Nodes.
  std::vector<Eigen::Vector2d> phone_node(raw.size());
  for (std::size_t k = 0; k < raw.size(); ++k) {
    PposNode n;
    n.t_s = raw[k].t_s;
    n.p_n_m = Eigen::Vector2d(x[k][0], x[k][1]);
    n.heading_correction_rad = wrap_pi(x[k][2]);
    n.walk_dir_rad = wrap_pi(dir_ins[k] + x[k][2]);
    if (res.covariance_ok) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(Pn[k].topLeftCorner<2, 2>(), Eigen::EigenvaluesOnly);
      n.sigma_m = std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()) + std::max(0.0, Pl.trace()));
      n.heading_sigma_rad = std::sqrt(std::max(0.0, Pn[k](2, 2)));
    } else {
      n.sigma_m = n.heading_sigma_rad = kNaN;
    }
    res.nodes.push_back(n);
    phone_node[k] = phone_at<double>(x[k].data(), dir_ins[k], lever.data());
  }

  // Control points: residuals and flags.
  for (std::size_t j = 0; j < cps.size(); ++j) {
    const CpRef& r = cp_ref[j];
    const Eigen::Vector2d p = (1 - r.w) * phone_node[r.a] + r.w * phone_node[r.a + 1];
    PposControlPoint c;
    c.t_s = cps[j].t_s;
    c.p_n_m = cps[j].p_n_m;
    c.residual_m = p - cps[j].p_n_m;
    c.flagged = c.residual_m.norm() > o.flag_sigmas * o.control_sigma_m;
    res.control_points.push_back(c);
  }

  // The phone's own attitude (its INS in the PDR filter), at the output rate.
  pdr::PdrTrack ph;
  try {
    pdr::PdrRunOptions po;
    po.start_heading_rad = 0.0;
    po.output_rate_hz = o.output_rate_hz;
    ph = pdr::run_pdr(rec, po);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(name + ": phone INS: " + e.what());
  }
  // Heading correction samples at every phone epoch inside the nodes' span: the walking direction
  // (interpolated between the nodes) minus the phone's device heading. Taken over continuous time,
  // not at the nodes only: at one gait phase the hand's yaw sway would alias into a constant offset.
  std::vector<double> te, cs{0.0}, cc{0.0};  // epoch times, prefix sums of sin and cos
  for (const pdr::TrackEpoch& e : ph.epochs) {
    if (e.t_s < tn.front() || e.t_s > tn.back() || !std::isfinite(e.heading_rad)) continue;
    const std::size_t a = interval_of(tn, e.t_s);
    const double u = std::clamp((e.t_s - tn[a]) / (tn[a + 1] - tn[a]), 0.0, 1.0);
    const double dir = res.nodes[a].walk_dir_rad + u * wrap_pi(res.nodes[a + 1].walk_dir_rad - res.nodes[a].walk_dir_rad);
    const double d = wrap_pi(dir - e.heading_rad);
    te.push_back(e.t_s);
    cs.push_back(cs.back() + std::sin(d));
    cc.push_back(cc.back() + std::cos(d));
  }

  // Catmull-Rom (non-uniform) through the phone positions at the nodes.
  auto tangent = [&](std::size_t k) -> Eigen::Vector2d {
    const std::size_t a = k == 0 ? 0 : k - 1, b = std::min(k + 1, raw.size() - 1);
    if (tn[b] - tn[a] <= 0) return Eigen::Vector2d::Zero();
    return (phone_node[b] - phone_node[a]) / (tn[b] - tn[a]);
  };
  for (const pdr::TrackEpoch& e : ph.epochs) {
    if (e.t_s < tn.front() || e.t_s > tn.back() || !std::isfinite(e.heading_rad)) continue;
    const std::size_t a = interval_of(tn, e.t_s);
    const double h = tn[a + 1] - tn[a];
    const double u = std::clamp((e.t_s - tn[a]) / h, 0.0, 1.0);
    const double u2 = u * u, u3 = u2 * u;
    const Eigen::Vector2d p = (2 * u3 - 3 * u2 + 1) * phone_node[a] + (u3 - 2 * u2 + u) * h * tangent(a) +
                              (-2 * u3 + 3 * u2) * phone_node[a + 1] + (u3 - u2) * h * tangent(a + 1);
    const std::size_t lo = io::first_at_or_after(te, e.t_s - o.heading_window_s);
    const std::size_t hi = io::first_after(te, e.t_s + o.heading_window_s);
    const double s = cs[hi] - cs[lo];
    const double c = cc[hi] - cc[lo];
    if (std::hypot(s, c) < 1e-6) continue;
    const double corr = std::atan2(s, c);
    const Eigen::Matrix3d C = Eigen::AngleAxisd(corr, Eigen::Vector3d::UnitZ()).toRotationMatrix() * e.C_b_n;
    io::PoseSample ps;
    ps.t_s = e.t_s;
    ps.p_n_m = Eigen::Vector3d(p.x(), p.y(), o.phone_height_m);
    ps.q_b_n = Eigen::Quaterniond(C).normalized();
    if (!res.poses.empty() && !(ps.t_s > res.poses.back().t_s)) continue;
    res.poses.push_back(ps);
    res.sigma_m.push_back((1 - u) * res.nodes[a].sigma_m + u * res.nodes[a + 1].sigma_m);
    res.heading_sigma_rad.push_back((1 - u) * res.nodes[a].heading_sigma_rad + u * res.nodes[a + 1].heading_sigma_rad);
  }
  if (res.poses.size() < 2) throw std::runtime_error(name + ": P-POS produced fewer than two phone poses");
  return res;
}

}  // namespace mfm::map
