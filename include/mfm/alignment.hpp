#pragma once
/// @file alignment.hpp
/// Initial alignment of a phone at rest: roll and pitch from the accelerometer (the specific force
/// of a phone at rest is the reaction to gravity, f_b = C_n_b [0, 0, g]), heading from the caller.

#include <cmath>

#include "mfm/frames.hpp"
#include "mfm/types.hpp"

namespace mfm {

/// C_b_n of a phone at rest whose mean specific force is f_b_mps2 (any length > 0: only its
/// direction is used) and whose device heading (frames.hpp device_heading(): the ENU yaw of the
/// horizontal projection of C_b_n (y_b - z_b), well defined from flat to upright) is
/// `heading_rad`. Returns false, leaving the output untouched, if f_b is zero or not finite, or the
/// heading of the levelled device is undefined (pitched about -45 deg or 135 deg).
template <class Scalar>
bool align_at_rest(const Vec3<Scalar>& f_b_mps2, Scalar heading_rad, Mat3<Scalar>* C_b_n) {
  using std::acos;
  using std::sqrt;
  const Scalar n = f_b_mps2.norm();
  if (!(n > Scalar(0)) || !f_b_mps2.allFinite()) return false;
  const Vec3<Scalar> up_b = f_b_mps2 / n;  // e_z of n, in b
  // Levelling: the smallest rotation that takes up_b to e_z (Rodrigues about up_b x e_z).
  const Vec3<Scalar> ez = Vec3<Scalar>::UnitZ();
  const Vec3<Scalar> axis = up_b.cross(ez);
  const Scalar s = axis.norm(), c = up_b.dot(ez);
  Mat3<Scalar> R0;
  if (s < Scalar(1e-6)) {
    R0 = c > Scalar(0) ? Mat3<Scalar>::Identity() : so3_exp<Scalar>(Vec3<Scalar>(kPi<Scalar>, Scalar(0), Scalar(0)));
  } else {
    using std::atan2;
    R0 = so3_exp<Scalar>(axis / s * atan2(s, c));
  }
  Scalar psi0 = 0;
  if (!device_heading(R0, &psi0)) return false;
  // A rotation about up keeps the phone level and turns its heading.
  *C_b_n = so3_exp<Scalar>(Vec3<Scalar>(Scalar(0), Scalar(0), wrap_pi(heading_rad - psi0))) * R0;
  return true;
}

}  // namespace mfm
