#pragma once
/// @file sim/field_model.hpp
/// The simulated magnetic field of a building floor: the Earth's field, a uniform building field,
/// and anomalies from magnetic dipoles (rebar, steel parts, radiators, chains of them for beams and
/// columns), evaluated in 3-D with analytic gradients.

#include <Eigen/Core>
#include <vector>

namespace mfm::sim {

/// A point magnetic dipole. Its field at r is (mu0 / 4 pi) (3 (m.u) u - m) / |d|^3 with d = r - p,
/// u = d / |d|; with m in A m^2 and distances in m, mu0 / 4 pi = 0.1 uT m^3 / (A m^2).
struct Dipole {
  Eigen::Vector3d p_n_m;     ///< position in n (ENU) [m]
  Eigen::Vector3d m_Am2;     ///< dipole moment [A m^2]
};

/// Parameters of the whole field.
struct FieldParams {
  Eigen::Vector3d earth_n_uT{1.08, 20.69, -44.39};  ///< Earth's field (ENU): 49 uT, inclination 65 deg, declination 3 deg
  Eigen::Vector3d building_n_uT{0.0, -5.0, 17.0};    ///< uniform part of the building's own field
  /// Each dipole acts fully within `taper_start_m` and fades out smoothly (C2) to zero at
  /// `taper_end_m`, so that a field evaluation visits only nearby sources. The taper is part of the
  /// model: field and gradient are exact for it.
  double taper_start_m = 5.0;
  double taper_end_m = 7.0;
};

/// The field model: B(r) and its Jacobian dB/dr, both in n, in uT and uT/m.
class FieldModel {
 public:
  FieldModel(FieldParams params, std::vector<Dipole> dipoles);

  /// Field at r (ENU, metres). If `dB_dr` is given, also the 3x3 Jacobian d B / d r [uT/m].
  Eigen::Vector3d field(const Eigen::Vector3d& r_n_m, Eigen::Matrix3d* dB_dr = nullptr) const;

  const FieldParams& params() const { return params_; }
  const std::vector<Dipole>& dipoles() const { return dipoles_; }

 private:
  FieldParams params_;
  std::vector<Dipole> dipoles_;
  // Spatial hash of the dipoles in the horizontal plane: cells of size cell_m.
  double cell_m_ = 2.0;
  double x0_ = 0, y0_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<std::vector<int>> bins_;
};

/// The field of one dipole at offset d = r - p (no taper), and optionally its Jacobian d B / d r.
Eigen::Vector3d dipole_field(const Eigen::Vector3d& m_Am2, const Eigen::Vector3d& d_m, Eigen::Matrix3d* dB_dr);

}  // namespace mfm::sim
