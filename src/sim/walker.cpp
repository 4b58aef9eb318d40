#include "mfm/sim/walker.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mfm/frames.hpp"
#include "mfm/io/time_series.hpp"

namespace mfm::sim {

namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kDeg = kPi / 180.0;

// Quintic smoothstep and its integral (C2 transitions from 0 to 1 over [0, 1]).
double smoothstep(double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
}
// Minimum-jerk profile (the same polynomial) and a C2 bump with peak 1 at 0.5.
double bump(double x) {
  if (x <= 0 || x >= 1) return 0;
  const double y = x * (1 - x);
  return 64.0 * y * y * y;
}

Eigen::Matrix3d rot_x(double a) {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return R;
}
Eigen::Matrix3d rot_y(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return R;
}
Eigen::Matrix3d rot_z(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}

// Uniform quintic B-spline at parameter u (segment floor(u), local x): value and derivatives in u.
// Quintic, so that curvature and its rate are continuous (C4 curve): the phone's acceleration,
// which depends on the rate of turn's derivative, has no jumps for the IMU to integrate over.
void bspline(const std::vector<Eigen::Vector2d>& P, double u, Eigen::Vector2d* c, Eigen::Vector2d* d1,
             Eigen::Vector2d* d2) {
  static const double M[6][6] = {{1, 26, 66, 26, 1, 0},      {-5, -50, 0, 50, 5, 0},   {10, 20, -60, 20, 10, 0},
                                 {-10, 20, 0, -20, 10, 0},  {5, -20, 30, -20, 5, 0},  {-1, 5, -10, 10, -5, 1}};
  const int nseg = static_cast<int>(P.size()) - 5;
  const int i = std::clamp(static_cast<int>(std::floor(u)), 0, nseg - 1);
  const double x = u - i;
  const double pw[6] = {1, x, x * x, x * x * x, x * x * x * x, x * x * x * x * x};
  const double dpw[6] = {0, 1, 2 * x, 3 * x * x, 4 * x * x * x, 5 * x * x * x * x};
  const double ddpw[6] = {0, 0, 2, 6 * x, 12 * x * x, 20 * x * x * x};
  // Only what is asked for (most calls want the first derivative alone, for the arc length).
  const auto blend = [&](const double* powers) {
    Eigen::Vector2d v = Eigen::Vector2d::Zero();
    for (int j = 0; j < 6; ++j) {
      double b = 0;
      for (int k = 0; k < 6; ++k) b += powers[k] * M[k][j];
      v += b * P[i + j];
    }
    return Eigen::Vector2d(v / 120.0);
  };
  if (c) *c = blend(pw);
  if (d1) *d1 = blend(dpw);
  if (d2) *d2 = blend(ddpw);
}

// Control polygon from waypoints: points close before and after each corner so that the curve
// turns with a walker's radius near the corner, legs subdivided so that the parameter runs evenly,
// and reflected end points so that the curve starts at the first waypoint and runs on past the last.
std::vector<Eigen::Vector2d> control_polygon(const std::vector<Eigen::Vector2d>& waypoints, double overrun_m) {
  // Consecutive waypoints closer than 0.2 m are one.
  std::vector<Eigen::Vector2d> wp{waypoints.front()};
  for (const auto& p : waypoints)
    if ((p - wp.back()).norm() >= 0.2) wp.push_back(p);
  if (wp.size() < 2) throw std::invalid_argument("Walk: the waypoints span less than 0.2 m");
  std::vector<Eigen::Vector2d> pts;
  for (std::size_t i = 0; i < wp.size(); ++i) {
    if (i == 0 || i + 1 == wp.size()) {
      pts.push_back(wp[i]);
      continue;
    }
    const Eigen::Vector2d d_in = (wp[i] - wp[i - 1]).normalized(), d_out = (wp[i + 1] - wp[i]).normalized();
    const double cross = d_in.x() * d_out.y() - d_in.y() * d_out.x();
    const double turn = std::atan2(cross, d_in.dot(d_out));  // signed turn angle, + left
    const double lin = (wp[i] - wp[i - 1]).norm(), lout = (wp[i + 1] - wp[i]).norm();
    if (std::abs(turn) <= 100.0 * kDeg) {
      const double a = std::min(2.0, lin / 2.5), b = std::min(2.0, lout / 2.5);
      pts.push_back(wp[i] - a * d_in);
      pts.push_back(wp[i]);
      pts.push_back(wp[i] + b * d_out);
      continue;
    }
    // A sharp turn or a U-turn: walk round a small arc (radius 0.8 m) instead of a cusp.
    const double R = 0.8;
    const double sgn = (std::abs(cross) < 1e-9 && d_in.dot(d_out) < 0) ? 1.0 : (turn > 0 ? 1.0 : -1.0);
    const double sweep = (std::abs(cross) < 1e-9 && d_in.dot(d_out) < 0) ? kPi : std::abs(turn);
    const Eigen::Vector2d n_left(-d_in.y(), d_in.x());
    const Eigen::Vector2d centre = wp[i] + sgn * R * n_left;
    const double a0 = std::atan2(wp[i].y() - centre.y(), wp[i].x() - centre.x());
    pts.push_back(wp[i] - std::min(1.5, lin / 2.5) * d_in);
    const int n = static_cast<int>(std::ceil(sweep / (30.0 * kDeg)));
    for (int k = 0; k <= n; ++k) {
      const double a = a0 + sgn * sweep * k / n;
      pts.push_back(centre + R * Eigen::Vector2d(std::cos(a), std::sin(a)));
    }
    pts.push_back(pts.back() + std::min(1.5, lout / 2.5) * d_out);
  }
  const Eigen::Vector2d dir_end = (wp.back() - wp[wp.size() - 2]).normalized();
  pts.push_back(wp.back() + overrun_m * dir_end);
  std::vector<Eigen::Vector2d> dense;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double len = (pts[i + 1] - pts[i]).norm();
    if (len < 1e-6) continue;
    const int n = std::max(1, static_cast<int>(std::ceil(len / 1.0)));
    for (int k = 0; k < n; ++k) dense.push_back(pts[i] + (pts[i + 1] - pts[i]) * (double(k) / n));
  }
  dense.push_back(pts.back());
  // Reflected end points so that the curve starts exactly at the first point (the quintic
  // basis is symmetric: C(0) = P0 when P_-k = 2 P0 - P_k) and ends at the overrun point.
  std::vector<Eigen::Vector2d> out;
  out.push_back(2 * dense[0] - dense[2]);
  out.push_back(2 * dense[0] - dense[1]);
  out.insert(out.end(), dense.begin(), dense.end());
  const std::size_t n = dense.size();
  out.push_back(2 * dense[n - 1] - dense[n - 2]);
  out.push_back(2 * dense[n - 1] - dense[n - 3]);
  return out;
}

}  // namespace

WalkerParams random_walker(Rng& rng) {
  WalkerParams w;
  w.step_freq_hz = rng.uniform(1.6, 2.0);
  w.step_length_m = rng.uniform(0.55, 0.75);
  w.gait_variation = rng.uniform(0.03, 0.07);
  w.phone_pitch_deg = rng.uniform(35.0, 60.0);
  w.phone_roll_deg = rng.uniform(-5.0, 5.0);
  w.phone_forward_m = rng.uniform(0.25, 0.40);
  w.phone_right_m = rng.uniform(0.0, 0.15);
  w.phone_height_m = rng.uniform(1.15, 1.45);
  w.bounce_m = rng.uniform(0.010, 0.030);
  w.sway_m = rng.uniform(0.005, 0.025);
  w.surge_m = rng.uniform(0.005, 0.015);
  w.pitch_sway_deg = rng.uniform(1.0, 3.0);
  w.roll_sway_deg = rng.uniform(1.0, 3.0);
  w.yaw_sway_deg = rng.uniform(1.5, 4.0);
  w.foot_lift_m = rng.uniform(0.08, 0.13);
  w.foot_swing_pitch_deg = rng.uniform(20.0, 30.0);
  return w;
}

Walk::Walk(const WalkPlan& plan, const WalkerParams& w, Rng& rng) : w_(w) {
  if (plan.waypoints_m.size() < 2) throw std::invalid_argument("Walk: need at least two waypoints");
  ctrl_ = control_polygon(plan.waypoints_m, 4.0);

  // Arc length table over the curve parameter (Gauss-Legendre, 5 points per sub-interval).
  const int nseg = static_cast<int>(ctrl_.size()) - 5;
  const int sub = 16;
  static const double gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
  static const double gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
  arc_u_.push_back(0);
  arc_s_.push_back(0);
  for (int k = 0; k < nseg * sub; ++k) {
    const double a = double(k) / sub, b = double(k + 1) / sub;
    double len = 0;
    for (int q = 0; q < 5; ++q) {
      Eigen::Vector2d d1;
      bspline(ctrl_, 0.5 * (a + b) + 0.5 * (b - a) * gx[q], nullptr, &d1, nullptr);
      len += gw[q] * d1.norm();
    }
    arc_u_.push_back(b);
    arc_s_.push_back(arc_s_.back() + 0.5 * (b - a) * len);
  }
  const double overrun = 4.0;
  const double target_s = arc_s_.back() - overrun;  // the last waypoint

  gait_period_s_ = rng.uniform(20.0, 40.0);
  gait_phase_a_ = rng.uniform(0, 2 * kPi);
  gait_phase_b_ = rng.uniform(0, 2 * kPi);
  sway_phase_ = rng.uniform(0, 2 * kPi);
  pitch_drift_phase_ = rng.uniform(0, 2 * kPi);

  // Speed-ratio schedule: start, random changes, stops; the end is placed once s(t) is known.
  const double t0 = plan.stand_start_s;
  transitions_.push_back({t0, 1.0, 1.2});
  double level = 1.0;
  const double v_nom = w_.step_freq_hz * w_.step_length_m;
  const double t_guess = t0 + target_s / (0.8 * v_nom) + 60.0;
  std::vector<std::pair<double, double>> stops = plan.stops;
  std::sort(stops.begin(), stops.end());
  std::vector<Transition> changes;
  std::vector<std::size_t> stop_index;  // first transition of each stop
  if (plan.speed_change_every_s > 0)
    for (double t = t0 + 2.0 + rng.uniform(0.5, 1.5) * plan.speed_change_every_s; t < t_guess;
         t += rng.uniform(0.5, 1.5) * plan.speed_change_every_s)
      changes.push_back({t, rng.uniform(-plan.speed_change_rel, plan.speed_change_rel), 2.0});
  // Merge changes and stops in time order, keeping the level bounded and stops clear of changes.
  std::size_t ci = 0;
  for (const auto& [ts, dur] : stops) {
    const double t_stop = t0 + ts;
    for (; ci < changes.size() && changes[ci].t0 + changes[ci].duration < t_stop - 0.5; ++ci) {
      const double target = std::clamp(level * (1 + changes[ci].delta), 0.8, 1.2);
      transitions_.push_back({changes[ci].t0, target - level, changes[ci].duration});
      level = target;
    }
    // (room for the stop to move by up to a stride, below)
    while (ci < changes.size() && changes[ci].t0 < t_stop + 1.0 + dur + 1.2 + 2.5) ++ci;
    stop_index.push_back(transitions_.size());
    transitions_.push_back({t_stop, -level, 1.0});
    transitions_.push_back({t_stop + 1.0 + dur, level, 1.2});
  }
  for (; ci < changes.size(); ++ci) {
    const double target = std::clamp(level * (1 + changes[ci].delta), 0.8, 1.2);
    transitions_.push_back({changes[ci].t0, target - level, changes[ci].duration});
    level = target;
  }

  // A walker stops with a foot on the ground: move each stop (a little later) so that the right
  // foot is in mid-stance when the deceleration ends.
  tabulate(t_guess);
  auto stride_phase = [&](double t) {
    const std::size_t k = std::min(static_cast<std::size_t>(std::max(0.0, t) / dt_tab_), phi_tab_.size() - 1);
    const double half = 0.5 * phi_tab_[k];
    return half - std::floor(half);
  };
  auto align_stop = [&](std::size_t first, std::size_t count) {
    for (int it = 0; it < 4; ++it) {
      const double rho = stride_phase(transitions_[first].t0 + transitions_[first].duration);
      if (rho > 0.05 && rho < w_.stance_fraction - 0.1) return;
      double d_rho = 0.5 * w_.stance_fraction - rho;
      if (d_rho < 0) d_rho += 1.0;
      const double shift = d_rho * 2.0 / w_.step_freq_hz;
      for (std::size_t j = first; j < first + count; ++j) transitions_[j].t0 += shift;
      tabulate(t_guess);
    }
  };
  for (std::size_t i : stop_index) align_stop(i, 2);

  // Find where to start slowing down so as to stop at the last waypoint.
  const double t_dec = 1.2;
  double t_stop = -1;
  for (std::size_t k = 0; k < s_tab_.size(); ++k) {
    const double t = static_cast<double>(k) * dt_tab_;
    if (t > t0 + 1.2 && s_tab_[k] + 0.5 * speed(t) * t_dec >= target_s) {
      t_stop = t;
      break;
    }
  }
  if (t_stop < 0) throw std::runtime_error("Walk: the walk does not reach its last waypoint (too many stops?)");
  std::vector<Transition> kept;
  for (const auto& tr : transitions_)
    if (tr.t0 + tr.duration <= t_stop) kept.push_back(tr);
  transitions_ = kept;
  tabulate(0.0);  // re-index the kept transitions (ratio() needs it)
  transitions_.push_back({t_stop, -ratio(t_stop), t_dec});
  tabulate(t_guess);
  align_stop(transitions_.size() - 1, 1);  // the last stop may overrun the last waypoint by a stride
  t_end_ = transitions_.back().t0 + t_dec + plan.stand_end_s;
  tabulate(t_end_ + 0.1);

  // Right-foot stances: mid-stance at step phase 2 j + stance_fraction / 2 * 2.
  const double phi_max = phi_tab_.back() + 4.0;
  std::size_t k = 0;
  for (int j = 0;; ++j) {
    const double phi_mid = 2.0 * j + w_.stance_fraction;  // half of the stance (0.6 of a 2-step stride)
    if (phi_mid > phi_max) break;
    while (k + 1 < phi_tab_.size() && phi_tab_[k + 1] < phi_mid) ++k;
    const double s = s_tab_[std::min(k, s_tab_.size() - 1)] + (phi_mid > phi_tab_.back() ? (phi_mid - phi_tab_.back()) * w_.step_length_m : 0.0);
    const PathPoint pp = path_at(s);
    const Eigen::Vector2d right(pp.tangent.y(), -pp.tangent.x());
    const Eigen::Vector2d f = pp.c + w_.foot_right_m * right;
    footfalls_.emplace_back(f.x(), f.y(), std::atan2(pp.tangent.y(), pp.tangent.x()));
  }
}

double Walk::ratio(double t) const {
  // Transitions that ended before t contribute their whole step (prefix sums); only those under
  // way are evaluated. transitions_ is in time order (tabulate() keeps it so).
  const std::size_t first_open = io::first_after(transition_t0_, t - max_duration_);
  double r = cumulative_delta_[first_open];
  for (std::size_t i = first_open; i < transitions_.size() && transitions_[i].t0 <= t; ++i)
    r += transitions_[i].delta * smoothstep((t - transitions_[i].t0) / transitions_[i].duration);
  return std::max(0.0, r);
}

double Walk::speed(double t) const {
  const double var = 1.0 + w_.gait_variation * std::sin(2 * kPi * t / gait_period_s_ + gait_phase_a_);
  return ratio(t) * w_.step_freq_hz * w_.step_length_m * var;
}

double Walk::cadence(double t) const {
  const double var = 1.0 + 0.5 * w_.gait_variation * std::sin(2 * kPi * t / (1.37 * gait_period_s_) + gait_phase_b_);
  return ratio(t) * w_.step_freq_hz * var;
}

void Walk::tabulate(double t_until) {
  std::stable_sort(transitions_.begin(), transitions_.end(), [](const Transition& a, const Transition& b) { return a.t0 < b.t0; });
  transition_t0_.clear();
  cumulative_delta_.assign(1, 0.0);
  max_duration_ = 0;
  for (const auto& tr : transitions_) {
    transition_t0_.push_back(tr.t0);
    cumulative_delta_.push_back(cumulative_delta_.back() + tr.delta);
    max_duration_ = std::max(max_duration_, tr.duration);
  }
  const std::size_t n = static_cast<std::size_t>(std::ceil(t_until / dt_tab_)) + 2;
  s_tab_.assign(n, 0.0);
  phi_tab_.assign(n, 0.0);
  for (std::size_t k = 1; k < n; ++k) {
    const double a = static_cast<double>(k - 1) * dt_tab_, m = a + 0.5 * dt_tab_, b = static_cast<double>(k) * dt_tab_;
    s_tab_[k] = s_tab_[k - 1] + dt_tab_ / 6.0 * (speed(a) + 4 * speed(m) + speed(b));  // Simpson
    phi_tab_[k] = phi_tab_[k - 1] + dt_tab_ / 6.0 * (cadence(a) + 4 * cadence(m) + cadence(b));
  }
}

template <class Rate>
double Walk::interpolate(const std::vector<double>& y, double t, Rate rate) const {
  // Cubic Hermite between table nodes with the exact rate at the nodes.
  const double x = std::clamp(t, 0.0, static_cast<double>(y.size() - 1) * dt_tab_) / dt_tab_;
  std::size_t k = std::min(static_cast<std::size_t>(x), y.size() - 2);
  const double kd = static_cast<double>(k), u = x - kd, h = dt_tab_;
  const double d0 = rate(kd * h) * h, d1 = rate((kd + 1) * h) * h;
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * y[k] + (u3 - 2 * u2 + u) * d0 + (-2 * u3 + 3 * u2) * y[k + 1] + (u3 - u2) * d1;
}

double Walk::distance_m(double t) const {
  return interpolate(s_tab_, t, [this](double x) { return speed(x); });
}

double Walk::phase(double t) const {
  return interpolate(phi_tab_, t, [this](double x) { return cadence(x); });
}

Walk::PathPoint Walk::path_at(double s) const {
  s = std::clamp(s, 0.0, arc_s_.back());
  std::size_t j = static_cast<std::size_t>(std::upper_bound(arc_s_.begin(), arc_s_.end(), s) - arc_s_.begin());
  j = std::clamp<std::size_t>(j, 1, arc_s_.size() - 1) - 1;
  // Newton on the arc length from the table node (the integrand |C'| is smooth and non-zero).
  double u = arc_u_[j] + (s - arc_s_[j]) / std::max(1e-9, arc_s_[j + 1] - arc_s_[j]) * (arc_u_[j + 1] - arc_u_[j]);
  static const double gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
  static const double gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
  for (int it = 0; it < 4; ++it) {
    double len = 0;
    const double a = arc_u_[j];
    for (int q = 0; q < 5; ++q) {
      Eigen::Vector2d d1;
      bspline(ctrl_, 0.5 * (a + u) + 0.5 * (u - a) * gx[q], nullptr, &d1, nullptr);
      len += gw[q] * d1.norm();
    }
    len *= 0.5 * (u - a);
    Eigen::Vector2d d1;
    bspline(ctrl_, u, nullptr, &d1, nullptr);
    u -= (arc_s_[j] + len - s) / d1.norm();
  }
  PathPoint pp;
  Eigen::Vector2d d1;
  bspline(ctrl_, u, &pp.c, &d1, nullptr);
  pp.tangent = d1.normalized();
  return pp;
}

void Walk::phone_pose(double t, Eigen::Vector3d& p, Eigen::Matrix3d& C) const {
  const PathPoint pp = path_at(distance_m(t));
  const double psi = std::atan2(pp.tangent.y(), pp.tangent.x());
  const double phi = phase(t);
  // Motion of the hand fades when standing: a = 1 - (1 - r)^3 below r = 1, so that it is C2.
  const double r = std::min(1.0, ratio(t));
  const double a = 1.0 - (1.0 - r) * (1.0 - r) * (1.0 - r);
  const Eigen::Vector3d fwd(pp.tangent.x(), pp.tangent.y(), 0), left(-pp.tangent.y(), pp.tangent.x(), 0);
  const double f = w_.phone_forward_m + a * w_.surge_m * std::sin(2 * kPi * phi + 0.5 * kPi);
  const double l = -w_.phone_right_m + a * w_.sway_m * std::sin(kPi * phi + sway_phase_);
  const double z = w_.phone_height_m + a * w_.bounce_m * std::sin(2 * kPi * phi);
  p = Eigen::Vector3d(pp.c.x(), pp.c.y(), 0) + f * fwd + l * left + z * Eigen::Vector3d::UnitZ();
  const double yaw = psi + a * w_.yaw_sway_deg * kDeg * std::sin(kPi * phi + sway_phase_ + 0.3);
  const double pitch = (w_.phone_pitch_deg + a * w_.pitch_sway_deg * std::sin(2 * kPi * phi + 1.0) +
                        1.5 * std::sin(2 * kPi * t / 23.0 + pitch_drift_phase_)) * kDeg;
  const double roll = (w_.phone_roll_deg + a * w_.roll_sway_deg * std::sin(kPi * phi + sway_phase_ + 1.2)) * kDeg;
  // Device y (top edge) along the heading, pitched up about device x, then rolled about device y.
  C = rot_z(yaw - 0.5 * kPi) * rot_x(pitch) * rot_y(roll);
}

void Walk::foot_pose(double t, Eigen::Vector3d& p, Eigen::Matrix3d& C) const {
  const double phi = std::max(0.0, phase(t));
  const double stride = phi / 2.0;
  const std::size_t j = std::min(static_cast<std::size_t>(stride), footfalls_.size() - 2);
  const double rho = stride - double(j);
  const Eigen::Vector3d& a = footfalls_[j];
  const Eigen::Vector3d& b = footfalls_[j + 1];
  const double stance = w_.stance_fraction;
  if (rho < stance) {
    p = Eigen::Vector3d(a.x(), a.y(), w_.foot_imu_height_m);
    C = rot_z(a.z());
    return;
  }
  const double tau = (rho - stance) / (1.0 - stance);
  const double m = smoothstep(tau);
  const Eigen::Vector2d xy = a.head<2>() + m * (b.head<2>() - a.head<2>());
  p = Eigen::Vector3d(xy.x(), xy.y(), w_.foot_imu_height_m + w_.foot_lift_m * bump(tau));
  const double yaw = a.z() + m * wrap_pi(b.z() - a.z());
  // Toe down after push-off, heel down before strike: one period of a sine inside a C2 bump.
  const double pitch = w_.foot_swing_pitch_deg * kDeg * std::sin(2 * kPi * tau) * bump(tau) / 0.9;
  C = rot_z(yaw) * rot_y(pitch);
}

bool Walk::foot_in_stance(double t) const {
  const double stride = std::max(0.0, phase(t)) / 2.0;
  return stride - std::floor(stride) < w_.stance_fraction;
}

Kinematics Walk::differentiate(double t, double h,
                               void (Walk::*pose)(double, Eigen::Vector3d&, Eigen::Matrix3d&) const) const {
  // Five-point central differences of the (smooth) pose: errors O(h^4).
  Eigen::Vector3d p[5];
  Eigen::Matrix3d C[5];
  for (int k = 0; k < 5; ++k) (this->*pose)(t + (k - 2) * h, p[k], C[k]);
  Kinematics out;
  out.p_n_m = p[2];
  out.C_b_n = C[2];
  out.v_n_mps = (p[0] - 8.0 * p[1] + 8.0 * p[3] - p[4]) / (12.0 * h);
  out.a_n_mps2 = (-p[0] + 16.0 * p[1] - 30.0 * p[2] + 16.0 * p[3] - p[4]) / (12.0 * h * h);
  const Eigen::Matrix3d Cdot = (C[0] - 8.0 * C[1] + 8.0 * C[3] - C[4]) / (12.0 * h);
  const Eigen::Matrix3d W = C[2].transpose() * Cdot;  // [w_b]x
  out.w_b_radps = 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
  return out;
}

Kinematics Walk::phone(double t) const { return differentiate(t, 2e-3, &Walk::phone_pose); }

Kinematics Walk::foot(double t) const {
  if (foot_in_stance(t - 4e-4) && foot_in_stance(t + 4e-4)) {
    Kinematics k;
    foot_pose(t, k.p_n_m, k.C_b_n);
    return k;  // at rest: zero velocity, acceleration and rate
  }
  return differentiate(t, 1e-4, &Walk::foot_pose);
}

std::vector<double> Walk::step_times() const {
  std::vector<double> out;
  double next = 1.0;
  for (std::size_t k = 1; k < phi_tab_.size(); ++k)
    while (phi_tab_[k] >= next) {
      const double frac = (next - phi_tab_[k - 1]) / (phi_tab_[k] - phi_tab_[k - 1]);
      out.push_back((static_cast<double>(k - 1) + frac) * dt_tab_);
      next += 1.0;
    }
  return out;
}

}  // namespace mfm::sim
