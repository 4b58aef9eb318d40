#pragma once
/// @file frames.hpp
/// Frame conventions of the whole project, settled once (see docs/formats.md, "Frames").
///
/// - Navigation frame n: local east-north-up (ENU), metres, x east, y north, z up, origin at a
///   recorded geodetic point. Gravity in n is g_n = [0, 0, -g].
/// - Body frame b of a phone: Android's device frame: x to the right of the screen, y up along
///   the screen (towards the top edge), z out of the screen towards the user.
/// - `C_b_n` is the rotation matrix that maps body coordinates to navigation coordinates,
///   v_n = C_b_n * v_b; `q_b_n` is the same rotation as a Hamilton unit quaternion (w first in
///   files). `C_n_b` = C_b_n^T maps the other way.
/// - Yaw (ENU) is counter-clockwise from east about z-up; a compass heading is clockwise from north.
///
/// Everything here is templated on the scalar and written with unqualified math calls after
/// `using std::...`, so that it stays usable with automatic-differentiation scalars.

#include <cmath>

#include "mfm/types.hpp"

namespace mfm {

/// Skew-symmetric matrix [v]x with [v]x * w = v.cross(w).
template <class Scalar>
Mat3<Scalar> skew(const Vec3<Scalar>& v) {
  Mat3<Scalar> S;
  S << Scalar(0), -v.z(), v.y(),
       v.z(), Scalar(0), -v.x(),
       -v.y(), v.x(), Scalar(0);
  return S;
}

/// Rotation matrix exp([phi]x) of a rotation vector phi [rad] (Rodrigues' formula, with a
/// second-order series below a small angle so that nothing divides by zero).
template <class Scalar>
Mat3<Scalar> so3_exp(const Vec3<Scalar>& phi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta2 = phi.squaredNorm();
  const Mat3<Scalar> K = skew(phi);
  Scalar a, b;  // R = I + a K + b K^2
  if (theta2 < Scalar(1e-8)) {
    a = Scalar(1) - theta2 / Scalar(6);
    b = Scalar(0.5) - theta2 / Scalar(24);
  } else {
    const Scalar theta = sqrt(theta2);
    a = sin(theta) / theta;
    b = (Scalar(1) - cos(theta)) / theta2;
  }
  return Mat3<Scalar>::Identity() + a * K + b * (K * K);
}

/// Rotation by `angle_rad` about the vertical (z-up) of n.
template <class Scalar>
Mat3<Scalar> rotation_about_up(Scalar angle_rad) {
  return so3_exp<Scalar>(Vec3<Scalar>(Scalar(0), Scalar(0), angle_rad));
}

/// Wraps an angle [rad] into (-pi, pi].
template <class Scalar>
Scalar wrap_pi(Scalar a) {
  using std::floor;
  const Scalar two_pi = Scalar(2) * kPi<Scalar>;
  a -= two_pi * floor((a + kPi<Scalar>) / two_pi);
  if (a <= -kPi<Scalar>) a += two_pi;
  return a;
}

/// Compass heading (clockwise from north) [rad] of an ENU yaw (counter-clockwise from east) [rad],
/// wrapped into (-pi, pi]. The map is its own inverse.
template <class Scalar>
Scalar compass_from_enu_yaw(Scalar yaw_rad) {
  return wrap_pi(kPi<Scalar> / Scalar(2) - yaw_rad);
}

/// q_b_n of Android's rotation vector (TYPE_ROTATION_VECTOR, GetSensorData's AHRS Quat(2..4)):
/// its x, y, z are the vector part of the unit quaternion that maps device coordinates to the
/// world frame (x east, y north, z up), the scalar part is the non-negative remainder.
/// Android's world frame is ENU, so the result is q_b_n in this project's convention.
template <class Scalar>
Quat<Scalar> q_b_n_from_android_rotation_vector(Scalar x, Scalar y, Scalar z) {
  using std::sqrt;
  const Scalar n2 = x * x + y * y + z * z;
  const Scalar w = n2 < Scalar(1) ? sqrt(Scalar(1) - n2) : Scalar(0);
  Quat<Scalar> q(w, x, y, z);
  q.normalize();
  return q;
}

/// Level heading of a handheld device: the ENU yaw psi [rad] (counter-clockwise from east) of the
/// horizontal projection of u = C_b_n (y_b - z_b), y_b the device's top edge, z_b out of the screen.
/// For a phone pitched by theta about its x axis (0 = flat, 90 deg = upright, screen to the user)
/// both y_b and -z_b project onto the walking direction, with horizontal length cos(theta) +
/// sin(theta) >= 1 over 0..90 deg; so the heading stays defined through the reading pose and the
/// upright pose (y_b alone degenerates at 90 deg, -z_b alone at 0 deg). It is undefined (returns
/// false, outputs untouched) when that length is below 0.1, i.e. near theta = -45 or 135 deg
/// (screen facing down or away). J_psi_phi (1 x 3) is d psi / d phi for C_b_n = exp([phi]x) C_ref.
template <class Scalar>
bool device_heading(const Mat3<Scalar>& C_b_n, Scalar* psi_rad, Eigen::Matrix<Scalar, 1, 3>* J_psi_phi = nullptr) {
  using std::atan2;
  const Vec3<Scalar> u = C_b_n.col(1) - C_b_n.col(2);
  const Scalar rho2 = u.x() * u.x() + u.y() * u.y();
  if (!(rho2 >= Scalar(0.01))) return false;
  *psi_rad = atan2(u.y(), u.x());
  // d psi = [-u_y, u_x, 0] du / rho2 with du = [phi]x u = -[u]x phi.
  if (J_psi_phi != nullptr) *J_psi_phi << -u.x() * u.z() / rho2, -u.y() * u.z() / rho2, Scalar(1);
  return true;
}

/// C_n_h: maps n to the level heading frame h of the device (x forward along psi, y to the left,
/// z up), i.e. the transpose of the rotation by psi about z.
template <class Scalar>
Mat3<Scalar> C_n_h_from_heading(Scalar psi_rad) {
  using std::cos;
  using std::sin;
  const Scalar c = cos(psi_rad), s = sin(psi_rad);
  Mat3<Scalar> C;
  C << c, s, Scalar(0),
       -s, c, Scalar(0),
       Scalar(0), Scalar(0), Scalar(1);
  return C;
}

}  // namespace mfm
