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

}  // namespace mfm
