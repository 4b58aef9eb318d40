#pragma once
/// @file sim/walker.hpp
/// Kinematics of a simulated walker carrying a phone in the reading pose, with a foot-mounted IMU.
///
/// The walker's path is a uniform quintic B-spline whose control polygon follows the waypoints, so
/// position, heading, curvature and its rate are continuous and the simulated IMU is consistent with
/// the pose. Speed and cadence are smooth functions of time (quintic smoothstep transitions: start,
/// speed changes, stops, end). The phone sits ahead of and beside the body, bobs and sways at the
/// step and stride frequencies and is pitched up in the reading pose; the right foot follows a
/// stance/swing gait with zero velocity in stance.

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "mfm/sim/rng.hpp"

namespace mfm::sim {

/// One walker's gait and how they hold the phone.
struct WalkerParams {
  double step_freq_hz = 1.8;          ///< nominal cadence [steps/s]
  double step_length_m = 0.65;        ///< nominal step length
  double gait_variation = 0.05;       ///< slow relative variation of cadence and step length
  double phone_pitch_deg = 50.0;      ///< reading pose: top edge up by this much
  double phone_roll_deg = 0.0;
  double phone_forward_m = 0.35;      ///< phone ahead of the body's path
  double phone_right_m = 0.10;        ///< phone right of the path
  double phone_height_m = 1.30;       ///< above the floor
  double bounce_m = 0.020;            ///< vertical amplitude at the step frequency
  double sway_m = 0.015;              ///< lateral amplitude at the stride frequency
  double surge_m = 0.010;             ///< forward amplitude at the step frequency
  double pitch_sway_deg = 2.0, roll_sway_deg = 2.0, yaw_sway_deg = 3.0;
  double foot_right_m = 0.10;         ///< right foot right of the path
  double foot_imu_height_m = 0.06;    ///< foot IMU above the floor in stance
  double foot_lift_m = 0.10;          ///< swing height
  double foot_swing_pitch_deg = 25.0; ///< pitch excursion during swing
  double stance_fraction = 0.6;       ///< of the stride
};

/// A walker drawn from realistic ranges (cadence 1.6-2.0 Hz, step 0.55-0.75 m, pitch 35-60 deg).
WalkerParams random_walker(Rng& rng);

/// What the walk does, besides following the waypoints.
struct WalkPlan {
  std::vector<Eigen::Vector2d> waypoints_m;  ///< in n (x east, y north); at least 2
  double stand_start_s = 5.0;                ///< standing still before the first step
  double stand_end_s = 3.0;                  ///< standing still after the last
  double speed_change_every_s = 15.0;        ///< mean interval between speed changes (0: none)
  double speed_change_rel = 0.15;            ///< their size (uniform +-)
  std::vector<std::pair<double, double>> stops;  ///< (time after start [s], duration [s]) standing still
};

/// Pose, velocity, acceleration and angular rate of a rigid body (phone or foot IMU).
struct Kinematics {
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_n_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d a_n_mps2 = Eigen::Vector3d::Zero();
  Eigen::Matrix3d C_b_n = Eigen::Matrix3d::Identity();  ///< body (phone / foot IMU) to n
  Eigen::Vector3d w_b_radps = Eigen::Vector3d::Zero();  ///< angular rate of b w.r.t. n, in b
};

class Walk {
 public:
  Walk(const WalkPlan& plan, const WalkerParams& walker, Rng& rng);

  double duration_s() const { return t_end_; }
  /// Kinematics of the phone at time t in [0, duration].
  Kinematics phone(double t) const;
  /// Kinematics of the right-foot IMU (body axes: x toe, y left, z up when flat).
  Kinematics foot(double t) const;
  /// Distance walked along the path [m] at t.
  double distance_m(double t) const;
  /// Times of the steps (the walker's step phase crossing each integer).
  std::vector<double> step_times() const;
  /// Whether the right foot is in stance (at rest) at t.
  bool foot_in_stance(double t) const;
  const WalkerParams& walker() const { return w_; }

 private:
  struct Transition {
    double t0, delta, duration;
  };
  struct PathPoint {
    Eigen::Vector2d c, tangent;
  };
  double ratio(double t) const;       // speed ratio r(t), 0 standing, ~1 walking
  double speed(double t) const;       // ds/dt
  double cadence(double t) const;     // dphi/dt [steps/s]
  double phase(double t) const;       // phi(t) [steps]
  PathPoint path_at(double s) const;  // curve point and unit tangent at arc length s
  void phone_pose(double t, Eigen::Vector3d& p, Eigen::Matrix3d& C) const;
  void foot_pose(double t, Eigen::Vector3d& p, Eigen::Matrix3d& C) const;
  Kinematics differentiate(double t, double h, void (Walk::*pose)(double, Eigen::Vector3d&, Eigen::Matrix3d&) const) const;
  void tabulate(double t_until);
  template <class Rate>
  double interpolate(const std::vector<double>& table, double t, Rate rate) const;

  WalkerParams w_;
  std::vector<Eigen::Vector2d> ctrl_;        // B-spline control points
  std::vector<double> arc_u_, arc_s_;        // arc length table
  std::vector<Transition> transitions_;     // in time order
  std::vector<double> transition_t0_, cumulative_delta_;  // index for ratio()
  double max_duration_ = 0;
  double gait_phase_a_ = 0, gait_phase_b_ = 0, gait_period_s_ = 30;
  double sway_phase_ = 0, pitch_drift_phase_ = 0;
  double dt_tab_ = 1e-3;
  std::vector<double> s_tab_, phi_tab_;      // s(t), phi(t) at t = k dt_tab
  double t_end_ = 0;
  std::vector<Eigen::Vector3d> footfalls_;   // x, y, yaw of each right-foot stance
};

}  // namespace mfm::sim
