#pragma once
/// @file heading_prior.hpp
/// Rough, uncertain heading priors from what the phone itself measures: its own orientation
/// estimate (Android rotation vector) or its magnetometer with the tilt from the accelerometer.
/// Indoors both are disturbed by the building's field (tens of degrees at times); the PDR takes them
/// with a large sigma and the magnetic matching corrects the heading later.
///
/// Headings are device headings (frames.hpp device_heading()): ENU yaw [rad] of the walking
/// direction of a hand-held phone. Android's rotation vector and the magnetometer both point to
/// magnetic north; pass the declination (east positive) to refer them to true north (the ENU frame
/// of this project). Core header: no allocation, exceptions or I/O.

#include <cmath>

#include "mfm/frames.hpp"
#include "mfm/types.hpp"

namespace mfm {

/// Device heading of the phone's own orientation estimate q_b_n whose world frame is magnetic
/// east-north-up; `declination_rad` (east positive) turns it to true north. Returns false where the
/// device heading is undefined.
template <class Scalar>
bool heading_from_orientation(const Quat<Scalar>& q_b_n_magnetic, Scalar declination_rad, Scalar* psi_rad) {
  Scalar psi = Scalar(0);
  if (!device_heading<Scalar>(q_b_n_magnetic.normalized().toRotationMatrix(), &psi)) return false;
  // Magnetic north is at ENU yaw pi/2 - declination: a yaw measured from it is smaller by -decl.
  *psi_rad = wrap_pi(psi - declination_rad);
  return true;
}

/// Device heading from the magnetometer m_b [uT] (bias-corrected as far as known) and an attitude
/// whose roll and pitch are right but whose yaw is arbitrary (e.g. align_at_rest with any heading):
/// the attitude is turned about the vertical until the field's horizontal part points to magnetic
/// north, which is at ENU yaw pi/2 - declination_rad. Returns false if the field is (nearly)
/// vertical in n or the device heading is undefined.
template <class Scalar>
bool heading_from_magnetometer(const Mat3<Scalar>& C_b_n_any_yaw, const Vec3<Scalar>& m_b_uT, Scalar declination_rad,
                               Scalar* psi_rad) {
  using std::atan2;
  using std::sqrt;
  if (!m_b_uT.allFinite()) return false;
  const Vec3<Scalar> m_n = C_b_n_any_yaw * m_b_uT;
  const Scalar h = sqrt(m_n.x() * m_n.x() + m_n.y() * m_n.y());
  if (!(h > Scalar(1e-3) * m_b_uT.norm()) || !(h > Scalar(0))) return false;
  const Scalar field_yaw = atan2(m_n.y(), m_n.x());
  const Scalar delta = kPi<Scalar> / Scalar(2) - declination_rad - field_yaw;
  Scalar psi = Scalar(0);
  if (!device_heading<Scalar>(rotation_about_up(delta) * C_b_n_any_yaw, &psi)) return false;
  *psi_rad = psi;
  return true;
}

}  // namespace mfm
