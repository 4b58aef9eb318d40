#pragma once
// A simulated phone walk for the core Locator tests (test_locator.cpp), made with the core's own
// types only (no library, no files): a phone held in the reading pose, 10 s at rest, then walking
// two laps of a circle on the synthetic field of matcher_test_world.hpp, with a vertical bounce at
// the step rate. Gyroscope 100 Hz, accelerometer and magnetometer 50 Hz; the magnetometer has a
// constant body-frame bias and noise. The walker is faster than the PDR's default step-length
// model says, so the PDR alone drifts, and the matching has something to correct.

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "core/matcher_test_world.hpp"

namespace locator_test {

constexpr double kG = 9.80665;

/// One sample of one stream.
struct Sample {
  enum Kind { kAcc, kGyro, kMag } kind;
  double t_s;
  Eigen::Vector3d v;
};

struct SimWalk {
  Eigen::Vector2d centre{15.0, 15.0};
  double radius_m = 9.0;
  double speed_mps = 1.3;   ///< the default step model gives about 1.17 m/s at 1.8 Hz
  double step_hz = 1.8;
  double bounce_m = 0.03;   ///< vertical amplitude of the hand's bounce
  double rest_s = 10.0;
  double walk_s = 90.0;
  double pitch_rad = 50 * kDeg;
  Eigen::Vector3d mag_bias_b{25.0, -15.0, 10.0};
  double mag_noise_uT = 0.3;
  unsigned seed = 3;

  /// True position [m] and walking direction (ENU yaw) at time t.
  void truth(double t, Eigen::Vector2d* p, double* yaw) const {
    const double s = std::max(0.0, t - rest_s) * speed_mps;
    const double a = s / radius_m;  // counter-clockwise from the circle's south point
    *p = centre + radius_m * Eigen::Vector2d(std::sin(a), -std::cos(a));
    *yaw = a;
  }
  double yaw_rate(double t) const { return t < rest_s ? 0.0 : speed_mps / radius_m; }
  /// Attitude: device y axis along the walk, pitched up by pitch_rad (reading pose).
  Eigen::Matrix3d C_b_n(double t) const {
    Eigen::Vector2d p;
    double yaw = 0;
    truth(t, &p, &yaw);
    return (Eigen::AngleAxisd(yaw - 0.5 * kPiD, Eigen::Vector3d::UnitZ()) *
            Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
  }
  /// The device heading at the start of the walk (frames.hpp: ENU yaw of the device's y axis).
  double start_heading_rad() const { return 0.0; }
  Eigen::Vector2d start_xy_m() const { return centre + Eigen::Vector2d(0, -radius_m); }

  /// Every sample of the three streams, merged in time order (magnetometer first at equal times).
  std::vector<Sample> samples() const {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    std::vector<Sample> out;
    const int n_gyro = static_cast<int>((rest_s + walk_s) * 100);
    for (int k = 0; k < n_gyro; ++k) {
      const double t = 0.01 * k;
      const Eigen::Matrix3d C = C_b_n(t);
      const bool walking = t >= rest_s;
      if (k % 2 == 0) {
        Eigen::Vector2d p;
        double yaw = 0;
        truth(t, &p, &yaw);
        const Eigen::Vector3d m = C.transpose() * synthetic_field(p.x(), p.y()) + mag_bias_b +
                                  mag_noise_uT * Eigen::Vector3d(n(rng), n(rng), n(rng));
        out.push_back({Sample::kMag, t, m});
        // Specific force in n (ENU, up): centripetal + the bounce's vertical acceleration + gravity.
        const double w = 2 * kPiD * step_hz;
        Eigen::Vector3d f_n(0, 0, kG);
        if (walking) {
          const Eigen::Vector2d inward = (centre - p).normalized();
          f_n.head<2>() += inward * (speed_mps * speed_mps / radius_m);
          f_n.z() += -bounce_m * w * w * std::sin(w * (t - rest_s));
        }
        out.push_back({Sample::kAcc, t, C.transpose() * f_n + 0.02 * Eigen::Vector3d(n(rng), n(rng), n(rng))});
      }
      const Eigen::Vector3d w_n(0, 0, yaw_rate(t));
      out.push_back({Sample::kGyro, t, C.transpose() * w_n + 0.002 * Eigen::Vector3d(n(rng), n(rng), n(rng))});
    }
    return out;
  }
};

/// Pushes one sample into `loc` (a Locator or a HypothesisBank), as its stream's push.
template <class L>
void push(L& loc, const Sample& s) {
  const mfm::Vec3<typename L::Scalar> v = s.v.cast<typename L::Scalar>();
  switch (s.kind) {
    case Sample::kAcc: loc.push_acc(s.t_s, v); break;
    case Sample::kGyro: loc.push_gyro(s.t_s, v); break;
    case Sample::kMag: loc.push_mag(s.t_s, v); break;
  }
}

}  // namespace locator_test
