#pragma once
/// @file ins.hpp
/// Simplified strapdown INS mechanisation (Eq. 8): no Earth rotation, no transport rate, flat
/// local ENU navigation frame with g_n = [0, 0, -g].
///
/// The paper writes Eq. 8 with first-order (Euler) steps. We integrate the same equations to second
/// order, which costs nothing and keeps the mechanisation's own error far below the sensors':
///   attitude  C_k = C_{k-1} exp([dtheta]x),  dtheta = (w_{k-1} + w_k) dt / 2 + (w_{k-1} x w_k) dt^2 / 12
///   velocity  v_k = v_{k-1} + (C_{k-1} f_{k-1} + C_k f_k) dt / 2 + g_n dt
///   position  r_k = r_{k-1} + (v_{k-1} + v_k) dt / 2
/// where w and f are the bias-corrected gyroscope and accelerometer samples at the two epochs.

#include "mfm/frames.hpp"
#include "mfm/types.hpp"

namespace mfm {

/// Navigation state of a strapdown INS.
template <class Scalar_>
struct InsState {
  using Scalar = Scalar_;
  Vec3<Scalar> p_n_m = Vec3<Scalar>::Zero();    ///< position in n [m]
  Vec3<Scalar> v_n_mps = Vec3<Scalar>::Zero();  ///< velocity in n [m/s]
  Mat3<Scalar> C_b_n = Mat3<Scalar>::Identity();///< attitude, body to n
};
using InsStated = InsState<double>;
using InsStatef = InsState<float>;

/// Gravity in n (ENU) [m/s^2].
template <class Scalar>
Vec3<Scalar> gravity_n() {
  return Vec3<Scalar>(Scalar(0), Scalar(0), -kStandardGravity_mps2<Scalar>);
}

/// One mechanisation step (Eq. 8) from epoch k-1 to k over dt [s], given the bias-corrected angular
/// rate w_b [rad/s] and specific force f_b [m/s^2] at both epochs.
template <class Scalar>
void ins_step(InsState<Scalar>& s, const Vec3<Scalar>& w0_b, const Vec3<Scalar>& f0_b, const Vec3<Scalar>& w1_b,
              const Vec3<Scalar>& f1_b, Scalar dt) {
  const Vec3<Scalar> dtheta = (w0_b + w1_b) * (dt / Scalar(2)) + w0_b.cross(w1_b) * (dt * dt / Scalar(12));
  const Mat3<Scalar> C0 = s.C_b_n;
  Mat3<Scalar> C1 = C0 * so3_exp(dtheta);
  // Keep C orthonormal against rounding (one Gram-Schmidt-like correction per step is plenty).
  C1 = (Scalar(1.5) * C1 - Scalar(0.5) * C1 * C1.transpose() * C1).eval();
  const Vec3<Scalar> v0 = s.v_n_mps;
  s.v_n_mps = v0 + (C0 * f0_b + C1 * f1_b) * (dt / Scalar(2)) + gravity_n<Scalar>() * dt;
  s.p_n_m += (v0 + s.v_n_mps) * (dt / Scalar(2));
  s.C_b_n = C1;
}

}  // namespace mfm
