#pragma once
/// @file eskf.hpp
/// The 16-state error-state Kalman filter of the INS-based PDR (Section V-A, Eqs. 9-16) and the
/// MFM position fix it receives (Eq. 22): nominal state, covariance prediction with the Eq. 11
/// transition, a generic fixed-size Joseph-form update (Eqs. 12-14) with an optional chi-square
/// gate, error injection, and the observation models with analytic Jacobians.
///
/// Error state and sign conventions (Eq. 9), settled once for the whole filter:
///   dx = [dr(3) dv(3) phi(3) dbg(3) dba(3) ds(1)], offsets eskf::kPos, kVel, kAtt, kBg, kBa, kScale.
///   Every error is "estimate minus truth": x_true = x_est - dx for r_n, v_n, b_g, b_a, s, and
///   C_b_n_true = exp(-[phi]x) C_b_n_est ~ (I - [phi]x) C_b_n_est, phi a small rotation vector in n
///   (so C_b_n_est C_b_n_true^T = exp([phi]x)). b_g, b_a are the sensor biases that are subtracted
///   from the raw samples (w_b = w_meas - b_g, f_b = f_meas - b_a). s is the step-length scale
///   (true step length = s * L of the empirical model, nominal 1); ds is its error.
///   An observation is a misclosure dz = h(x_est) - z ~ H dx (Eqs. 15, 22), with H = dh/d(dx) at
///   x_est = x_true (+) dx; injection applies x_est <- x_est (-) dx.
///   With one sign for every error the continuous dynamics are
///     dr' = dv,  dv' = -[f_n]x phi - C_b_n dba,  phi' = -C_b_n dbg,  dbg' = -dbg / tau_g,
///     dba' = -dba / tau_a,  ds' = 0  (plus noise).
///   Eq. 11 as printed has +[f_n]x, +C_b_n dt and -C_b_n dt in these places: it takes phi of the
///   opposite sign (C_true = (I + [phi]x) C_est) and the bias errors as the residual sensor errors
///   (truth minus estimate). Flipping phi, dbg and dba turns one into the other.
///
/// Core header: Eigen and the standard library only, fixed-size matrices, no allocation,
/// exceptions, I/O or threads. Functions return a status; on failure their outputs are untouched.

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "mfm/frames.hpp"
#include "mfm/ins.hpp"
#include "mfm/types.hpp"

namespace mfm {

namespace detail {
/// Keeps a parameter out of template argument deduction, so that Eigen expressions and literals
/// convert to the Scalar deduced from the state.
template <class T> struct NonDeduced { using type = T; };
template <class T> using non_deduced_t = typename NonDeduced<T>::type;
}  // namespace detail

namespace eskf {
/// Offsets of the error-state blocks (Eq. 9); see the file comment for their signs.
constexpr int kPos = 0, kVel = 3, kAtt = 6, kBg = 9, kBa = 12, kScale = 15, kDim = 16;
/// Dimension of the continuous process noise w = [n_g(3) n_a(3) w_bg(3) w_ba(3) w_s(1)].
constexpr int kNoiseDim = 13;
constexpr int kNoiseGyro = 0, kNoiseAccel = 3, kNoiseBg = 6, kNoiseBa = 9, kNoiseScale = 12;
/// Bit of error state i in a state mask (eskf_update's consider_states).
constexpr unsigned state_bit(int i) { return 1u << i; }
}  // namespace eskf

template <class Scalar> using ErrorVec = Eigen::Matrix<Scalar, eskf::kDim, 1>;
template <class Scalar> using ErrorMat = Eigen::Matrix<Scalar, eskf::kDim, eskf::kDim>;
template <class Scalar> using NoiseJacobian = Eigen::Matrix<Scalar, eskf::kDim, eskf::kNoiseDim>;

/// Nominal state of the PDR: the strapdown state (Eq. 8) plus the sensor biases and step scale.
template <class Scalar_>
struct EskfNominal {
  using Scalar = Scalar_;
  InsState<Scalar> ins;                        ///< r_n [m], v_n [m/s], C_b_n
  Vec3<Scalar> b_g = Vec3<Scalar>::Zero();     ///< gyroscope bias, body frame [rad/s]
  Vec3<Scalar> b_a = Vec3<Scalar>::Zero();     ///< accelerometer bias, body frame [m/s^2]
  Scalar s = Scalar(1);                        ///< step-length scale [-]
};
using EskfNominald = EskfNominal<double>;
using EskfNominalf = EskfNominal<float>;

/// Process noise parameters (continuous-time densities). A bias with tau <= 0 is a random walk;
/// with tau > 0 a first-order Gauss-Markov process driven by the same white noise
/// (steady-state sigma = rw * sqrt(tau / 2)). The defaults are of the order of phone MEMS sensors.
template <class Scalar_>
struct EskfNoise {
  using Scalar = Scalar_;
  Scalar gyro_arw_radps_per_sqrtHz = Scalar(1e-3);       ///< gyro white noise [rad/s/sqrt(Hz)]
  Scalar accel_vrw_mps2_per_sqrtHz = Scalar(1e-2);       ///< accel white noise [m/s^2/sqrt(Hz)]
  Scalar gyro_bias_rw_radps_per_sqrts = Scalar(1e-5);    ///< gyro bias driving noise [rad/s/sqrt(s)]
  Scalar gyro_bias_tau_s = Scalar(0);                    ///< gyro bias correlation time [s], <= 0: random walk
  Scalar accel_bias_rw_mps2_per_sqrts = Scalar(1e-4);    ///< accel bias driving noise [m/s^2/sqrt(s)]
  Scalar accel_bias_tau_s = Scalar(0);                   ///< accel bias correlation time [s], <= 0: random walk
  Scalar scale_rw_per_sqrts = Scalar(0);                 ///< step-scale random walk [1/sqrt(s)], 0: constant (Eq. 11)
};

/// The filter: nominal state, error-state estimate dx (zero after every injection) and its
/// covariance P, plus update counters.
template <class Scalar_>
struct Eskf {
  using Scalar = Scalar_;
  EskfNominal<Scalar> nominal;
  ErrorVec<Scalar> dx = ErrorVec<Scalar>::Zero();
  ErrorMat<Scalar> P = ErrorMat<Scalar>::Identity();
  int updates_accepted = 0;  ///< updates that returned Ok
  int updates_rejected = 0;  ///< updates refused by the chi-square gate
};
using Eskfd = Eskf<double>;
using Eskff = Eskf<float>;

enum class EskfStatus {
  Ok,
  NotPositiveDefinite,  ///< the innovation covariance H P H^T + R is not positive definite
  Rejected,             ///< the normalised innovation squared exceeded the gate
  InvalidInput,         ///< non-finite input, or dt <= 0, or a step interval <= 0
  DegenerateHeading     ///< the device's level heading is undefined (see device_heading())
};

/// Result of a measurement update: status and normalised innovation squared
/// y^T S^-1 y (y = dz - H dx, S = H P H^T + R); nis is 0 unless it could be computed.
template <class Scalar>
struct EskfUpdateResult {
  EskfStatus status = EskfStatus::InvalidInput;
  Scalar nis = Scalar(0);
};

/// A linearised observation of dimension M: misclosure dz = h(x_est) - z, Jacobian H = dh/d(dx),
/// noise covariance R.
template <class Scalar, int M>
struct EskfObservation {
  Eigen::Matrix<Scalar, M, 1> dz = Eigen::Matrix<Scalar, M, 1>::Zero();
  Eigen::Matrix<Scalar, M, eskf::kDim> H = Eigen::Matrix<Scalar, M, eskf::kDim>::Zero();
  Eigen::Matrix<Scalar, M, M> R = Eigen::Matrix<Scalar, M, M>::Identity();
};

// ---------------------------------------------------------------------------------------------
// Nominal state and error algebra

/// Removes an error estimate from a nominal state: x <- x (-) dx, i.e. r -= dr, v -= dv,
/// C_b_n <- exp(-[phi]x) C_b_n, b_g -= dbg, b_a -= dba, s -= ds (the file's sign convention).
template <class Scalar>
void eskf_correct(EskfNominal<Scalar>& x, const ErrorVec<Scalar>& dx) {
  using namespace eskf;
  x.ins.p_n_m -= dx.template segment<3>(kPos);
  x.ins.v_n_mps -= dx.template segment<3>(kVel);
  const Vec3<Scalar> phi = dx.template segment<3>(kAtt);
  x.ins.C_b_n = (so3_exp<Scalar>(-phi) * x.ins.C_b_n).eval();
  x.b_g -= dx.template segment<3>(kBg);
  x.b_a -= dx.template segment<3>(kBa);
  x.s -= dx[kScale];
}

/// Error-state reset of the ESKF: injects f.dx into the nominal state and sets dx to zero.
/// (The covariance reset Jacobian I - [phi/2]x is taken as identity, the usual first-order choice.)
template <class Scalar>
void eskf_inject(Eskf<Scalar>& f) {
  eskf_correct(f.nominal, f.dx);
  f.dx.setZero();
}

/// One nominal propagation step over dt [s] from raw gyroscope w_meas [rad/s] and accelerometer
/// f_meas [m/s^2] samples (body frame) at both epochs: bias correction, Eq. 8 (ins_step), bias
/// decay of Gauss-Markov biases. The scale is constant. If f_n is not null it receives the mean
/// specific force in n over the step, (C_0 f_0 + C_1 f_1) / 2, used by the transition.
template <class Scalar>
void eskf_nominal_step(EskfNominal<Scalar>& x, const Vec3<Scalar>& w0_meas, const Vec3<Scalar>& f0_meas,
                       const Vec3<Scalar>& w1_meas, const Vec3<Scalar>& f1_meas, Scalar dt,
                       const EskfNoise<Scalar>& noise, Vec3<Scalar>* f_n = nullptr) {
  using std::exp;
  const Vec3<Scalar> f0_b = f0_meas - x.b_a, f1_b = f1_meas - x.b_a;
  const Mat3<Scalar> C0 = x.ins.C_b_n;
  ins_step(x.ins, Vec3<Scalar>(w0_meas - x.b_g), f0_b, Vec3<Scalar>(w1_meas - x.b_g), f1_b, dt);
  if (f_n != nullptr) *f_n = (C0 * f0_b + x.ins.C_b_n * f1_b) * Scalar(0.5);
  if (noise.gyro_bias_tau_s > Scalar(0)) x.b_g *= exp(-dt / noise.gyro_bias_tau_s);
  if (noise.accel_bias_tau_s > Scalar(0)) x.b_a *= exp(-dt / noise.accel_bias_tau_s);
}

// ---------------------------------------------------------------------------------------------
// Prediction (Eqs. 10-11)

/// Continuous-time error dynamics F (dx' = F dx + G w) at attitude C_b_n and specific force
/// f_n = C_b_n f_b [m/s^2] in n; see the file comment for the blocks.
template <class Scalar>
ErrorMat<Scalar> eskf_F(const Mat3<Scalar>& C_b_n, const Vec3<Scalar>& f_n, const EskfNoise<Scalar>& noise) {
  using namespace eskf;
  ErrorMat<Scalar> F = ErrorMat<Scalar>::Zero();
  F.template block<3, 3>(kPos, kVel).setIdentity();
  F.template block<3, 3>(kVel, kAtt) = -skew(f_n);
  F.template block<3, 3>(kVel, kBa) = -C_b_n;
  F.template block<3, 3>(kAtt, kBg) = -C_b_n;
  if (noise.gyro_bias_tau_s > Scalar(0))
    F.template block<3, 3>(kBg, kBg) = Mat3<Scalar>::Identity() * (Scalar(-1) / noise.gyro_bias_tau_s);
  if (noise.accel_bias_tau_s > Scalar(0))
    F.template block<3, 3>(kBa, kBa) = Mat3<Scalar>::Identity() * (Scalar(-1) / noise.accel_bias_tau_s);
  return F;
}

/// Continuous-time noise input matrix G (16 x 13) for w = [n_g n_a w_bg w_ba w_s]: the sensor
/// white noises enter the attitude and velocity errors through C_b_n, the driving noises the biases
/// and the scale directly (signs follow dx = estimate - truth).
template <class Scalar>
NoiseJacobian<Scalar> eskf_G(const Mat3<Scalar>& C_b_n) {
  using namespace eskf;
  NoiseJacobian<Scalar> G = NoiseJacobian<Scalar>::Zero();
  G.template block<3, 3>(kVel, kNoiseAccel) = C_b_n;
  G.template block<3, 3>(kAtt, kNoiseGyro) = C_b_n;
  G.template block<3, 3>(kBg, kNoiseBg) = -Mat3<Scalar>::Identity();
  G.template block<3, 3>(kBa, kNoiseBa) = -Mat3<Scalar>::Identity();
  G(kScale, kNoiseScale) = Scalar(-1);
  return G;
}

/// Diagonal of the continuous noise spectral density Qc matching eskf_G's noise vector.
template <class Scalar>
Eigen::Matrix<Scalar, eskf::kNoiseDim, 1> eskf_Qc_diagonal(const EskfNoise<Scalar>& n) {
  using namespace eskf;
  Eigen::Matrix<Scalar, kNoiseDim, 1> q;
  q.template segment<3>(kNoiseGyro).setConstant(n.gyro_arw_radps_per_sqrtHz * n.gyro_arw_radps_per_sqrtHz);
  q.template segment<3>(kNoiseAccel).setConstant(n.accel_vrw_mps2_per_sqrtHz * n.accel_vrw_mps2_per_sqrtHz);
  q.template segment<3>(kNoiseBg).setConstant(n.gyro_bias_rw_radps_per_sqrts * n.gyro_bias_rw_radps_per_sqrts);
  q.template segment<3>(kNoiseBa).setConstant(n.accel_bias_rw_mps2_per_sqrts * n.accel_bias_rw_mps2_per_sqrts);
  q[kNoiseScale] = n.scale_rw_per_sqrts * n.scale_rw_per_sqrts;
  return q;
}

/// Discrete transition of Eq. 11, Phi = I + F dt (first order, as in the paper).
template <class Scalar>
ErrorMat<Scalar> eskf_Phi(const ErrorMat<Scalar>& F, Scalar dt) {
  return ErrorMat<Scalar>::Identity() + F * dt;
}

namespace detail {
/// eskf_Q with Phi and G as SparseRows.
template <class Scalar>
ErrorMat<Scalar> eskf_Q_sparse(const SparseRows<Scalar, eskf::kDim, eskf::kDim>& Phi,
                               const SparseRows<Scalar, eskf::kDim, eskf::kNoiseDim>& G,
                               const Eigen::Matrix<Scalar, eskf::kNoiseDim, 1>& qc_diagonal, Scalar dt) {
  // G Qc, then (G Qc) G^T over G's places, term by term as mul(G Qc, G^T) sums it.
  NoiseJacobian<Scalar> GQc = NoiseJacobian<Scalar>::Zero();
  for (int i = 0; i < eskf::kDim; ++i)
    for (int t = 0; t < G.count[i]; ++t) GQc(i, G.col[i][t]) = G.value[i][t] * qc_diagonal[G.col[i][t]];
  const ErrorMat<Scalar> GQG = G.times_transpose_of(GQc);
  ErrorMat<Scalar> Q = (Phi.times_transpose_of(Phi.times(GQG)) + GQG) * (dt * Scalar(0.5));
  return ((Q + Q.transpose()) * Scalar(0.5)).eval();
}

/// Places that eskf_F's transition and eskf_G can fill (a superset of their nonzeros for any
/// attitude, specific force and noise), found once from the functions themselves at values with
/// no zeros.
template <class Scalar>
const SparseRows<Scalar, eskf::kDim, eskf::kDim>& eskf_Phi_pattern() {
  static const SparseRows<Scalar, eskf::kDim, eskf::kDim> pattern = [] {
    EskfNoise<Scalar> noise;
    noise.gyro_bias_tau_s = noise.accel_bias_tau_s = Scalar(2);
    const ErrorMat<Scalar> F = eskf_F(Mat3<Scalar>(Mat3<Scalar>::Constant(Scalar(1))), Vec3<Scalar>(Vec3<Scalar>::Constant(Scalar(1))), noise);
    return SparseRows<Scalar, eskf::kDim, eskf::kDim>(eskf_Phi(F, Scalar(1)));
  }();
  return pattern;
}
template <class Scalar>
const SparseRows<Scalar, eskf::kDim, eskf::kNoiseDim>& eskf_G_pattern() {
  static const SparseRows<Scalar, eskf::kDim, eskf::kNoiseDim> pattern(eskf_G(Mat3<Scalar>(Mat3<Scalar>::Constant(Scalar(1)))));
  return pattern;
}
}  // namespace detail

/// Discrete process noise over dt by the trapezoidal rule:
/// Q = (Phi G Qc G^T Phi^T + G Qc G^T) dt / 2. Phi and G are mostly zeros: their products skip the
/// zeros (SparseRows), the same bits as the dense products.
template <class Scalar>
ErrorMat<Scalar> eskf_Q(const ErrorMat<Scalar>& Phi, const NoiseJacobian<Scalar>& G,
                        const Eigen::Matrix<Scalar, eskf::kNoiseDim, 1>& qc_diagonal, Scalar dt) {
  return detail::eskf_Q_sparse(SparseRows<Scalar, eskf::kDim, eskf::kDim>(Phi),
                               SparseRows<Scalar, eskf::kDim, eskf::kNoiseDim>(G), qc_diagonal, dt);
}

/// Prediction over one IMU interval dt [s] (raw samples at both epochs, body frame): propagates the
/// nominal state (eskf_nominal_step), dx <- Phi dx and P <- Phi P Phi^T + Q (symmetrised), with
/// Phi and G taken at the attitude of the start of the interval and the mean specific force.
/// Products with Phi skip its zeros (the same bits as dense; about 46 of its 256 entries are
/// nonzero). If Phi_out is not null it receives Phi. Returns InvalidInput (nothing changed) for dt <= 0 or
/// non-finite samples.
template <class Scalar>
EskfStatus eskf_predict(Eskf<Scalar>& f, const Vec3<Scalar>& w0_meas, const Vec3<Scalar>& f0_meas,
                        const Vec3<Scalar>& w1_meas, const Vec3<Scalar>& f1_meas, Scalar dt,
                        const EskfNoise<Scalar>& noise, ErrorMat<Scalar>* Phi_out = nullptr) {
  using std::isfinite;
  if (!(dt > Scalar(0)) || !isfinite(dt) || !w0_meas.allFinite() || !f0_meas.allFinite() || !w1_meas.allFinite() ||
      !f1_meas.allFinite())
    return EskfStatus::InvalidInput;
  const Mat3<Scalar> C0 = f.nominal.ins.C_b_n;
  Vec3<Scalar> f_n;
  eskf_nominal_step(f.nominal, w0_meas, f0_meas, w1_meas, f1_meas, dt, noise, &f_n);
  const ErrorMat<Scalar> Phi = eskf_Phi(eskf_F(C0, f_n, noise), dt);
  const SparseRows<Scalar, eskf::kDim, eskf::kDim> Phi_s(detail::eskf_Phi_pattern<Scalar>(), Phi);
  const SparseRows<Scalar, eskf::kDim, eskf::kNoiseDim> G_s(detail::eskf_G_pattern<Scalar>(), eskf_G(C0));
  const ErrorMat<Scalar> Q = detail::eskf_Q_sparse(Phi_s, G_s, eskf_Qc_diagonal(noise), dt);
  f.dx = Phi_s.times(f.dx);
  const ErrorMat<Scalar> P = Phi_s.times_transpose_of(Phi_s.times(f.P)) + Q;
  f.P = (P + P.transpose()) * Scalar(0.5);
  if (Phi_out != nullptr) *Phi_out = Phi;
  return EskfStatus::Ok;
}

// ---------------------------------------------------------------------------------------------
// Update (Eqs. 12-14)

/// The normalised innovation squared y^T S^-1 y of an observation (y = dz - H dx, S = H P H^T + R)
/// without updating: e.g. to gate on part of a larger observation. Ok, InvalidInput (non-finite
/// input) or NotPositiveDefinite (S); *nis is set on Ok only.
template <class Scalar, int M>
EskfStatus eskf_nis(const Eskf<Scalar>& f, const EskfObservation<Scalar, M>& obs, Scalar* nis) {
  using MatM = Eigen::Matrix<Scalar, M, M>;
  if (!obs.dz.allFinite() || !obs.H.allFinite() || !obs.R.allFinite()) return EskfStatus::InvalidInput;
  MatM S = mul(mul(obs.H, f.P), obs.H.transpose()) + obs.R;
  S = ((S + S.transpose()) * Scalar(0.5)).eval();
  const Eigen::LLT<MatM> llt(S);
  if (llt.info() != Eigen::Success || !S.allFinite()) return EskfStatus::NotPositiveDefinite;
  *nis = llt.matrixL().solve(Eigen::Matrix<Scalar, M, 1>(obs.dz - mul(obs.H, f.dx))).squaredNorm();
  return EskfStatus::Ok;
}

/// Measurement update with an M-dimensional observation: y = dz - H dx, S = H P H^T + R (Cholesky),
/// K = P H^T S^-1 (Eq. 14, by a solve), dx += K y (Eq. 12), Joseph form
/// P = (I - K H) P (I - K H)^T + K R K^T (Eq. 13), symmetrised.
/// nis_gate > 0 enables a chi-square gate: the update is Rejected if y^T S^-1 y > nis_gate (pass
/// the chi-square quantile for M degrees of freedom, e.g. 10.83 / 13.82 / 16.27 for M = 1 / 2 / 3
/// at 99.9 %). On any status but Ok, dx and P are unchanged. Counts accepted and rejected updates.
/// `consider_states` (bit i = error state i, e.g. eskf::state_bit(eskf::kScale)) marks Schmidt
/// "consider" states: their rows of K are zeroed, so the observation does not move them, while the
/// Joseph form (valid for any gain) still carries their uncertainty into P consistently. The PDR
/// uses it to keep the pseudo-velocity from estimating the step scale it is itself built on.
template <class Scalar, int M>
EskfUpdateResult<Scalar> eskf_update(Eskf<Scalar>& f, const EskfObservation<Scalar, M>& obs,
                                     detail::non_deduced_t<Scalar> nis_gate = Scalar(0),
                                     unsigned consider_states = 0u) {
  using namespace eskf;
  using MatM = Eigen::Matrix<Scalar, M, M>;
  using VecM = Eigen::Matrix<Scalar, M, 1>;
  using MatMN = Eigen::Matrix<Scalar, M, kDim>;
  EskfUpdateResult<Scalar> result;
  if (!obs.dz.allFinite() || !obs.H.allFinite() || !obs.R.allFinite()) return result;  // InvalidInput
  const VecM y = obs.dz - mul(obs.H, f.dx);
  const MatMN HP = mul(obs.H, f.P);
  MatM S = mul(HP, obs.H.transpose()) + obs.R;
  S = ((S + S.transpose()) * Scalar(0.5)).eval();
  const Eigen::LLT<MatM> llt(S);
  if (llt.info() != Eigen::Success || !S.allFinite()) {
    result.status = EskfStatus::NotPositiveDefinite;
    return result;
  }
  result.nis = llt.matrixL().solve(y).squaredNorm();
  if (nis_gate > Scalar(0) && !(result.nis <= nis_gate)) {
    result.status = EskfStatus::Rejected;
    ++f.updates_rejected;
    return result;
  }
  // K^T = S^-1 H P (P symmetric), column by column: Eigen's solve with a matrix right-hand side
  // would instantiate its blocked triangular kernels (see mul).
  MatMN Kt;
  for (int j = 0; j < kDim; ++j) Kt.col(j) = llt.solve(HP.col(j));
  for (int i = 0; i < kDim; ++i)
    if ((consider_states >> i) & 1u) Kt.col(i).setZero();
  const Eigen::Matrix<Scalar, kDim, M> K = Kt.transpose();
  f.dx += mul(K, y);
  const ErrorMat<Scalar> A = ErrorMat<Scalar>::Identity() - mul(K, obs.H);
  const ErrorMat<Scalar> P = mul(mul(A, f.P), A.transpose()) + mul(mul(K, obs.R), Kt);
  f.P = (P + P.transpose()) * Scalar(0.5);
  ++f.updates_accepted;
  result.status = EskfStatus::Ok;
  return result;
}

// ---------------------------------------------------------------------------------------------
// Observation models (Eqs. 15-16, 22)

/// Pseudo-velocity observation while walking (Eqs. 15-16, taken in the level heading frame h of
/// device_heading(), not the tilted body frame): h(x) = C_n_h v_n, z = [s L / T, 0, 0]
/// (forward, lateral (left), vertical) [m/s], so dz = C_n_h v_n - [s L / T, 0, 0] and
/// H = [0, C_n_h, d(C_n_h v_n)/dphi, 0, 0, -[L / T, 0, 0]^T].
/// step_length_m: L of the empirical model [m]; step_interval_s: T = t_k - t_{k-1} [s] > 0;
/// sigma_mps: noise of (forward, lateral, vertical) [m/s] > 0.
template <class Scalar>
EskfStatus pseudo_velocity_observation(const EskfNominal<Scalar>& x, detail::non_deduced_t<Scalar> step_length_m,
                                       detail::non_deduced_t<Scalar> step_interval_s,
                                       const Vec3<detail::non_deduced_t<Scalar>>& sigma_mps,
                                       EskfObservation<Scalar, 3>* obs) {
  using namespace eskf;
  using std::isfinite;
  if (!(step_interval_s > Scalar(0)) || !isfinite(step_interval_s) || !isfinite(step_length_m) ||
      !(sigma_mps.minCoeff() > Scalar(0)) || !sigma_mps.allFinite())
    return EskfStatus::InvalidInput;
  Scalar psi = Scalar(0);
  Eigen::Matrix<Scalar, 1, 3> J_psi_phi;
  if (!device_heading(x.ins.C_b_n, &psi, &J_psi_phi)) return EskfStatus::DegenerateHeading;
  const Mat3<Scalar> C_n_h = C_n_h_from_heading(psi);
  const Vec3<Scalar> v_h = C_n_h * x.ins.v_n_mps;
  const Scalar speed = step_length_m / step_interval_s;
  // d(C_n_h v)/d psi = -[e_z]x v_h.
  const Vec3<Scalar> dvh_dpsi(v_h.y(), -v_h.x(), Scalar(0));
  obs->dz = v_h - Vec3<Scalar>(x.s * speed, Scalar(0), Scalar(0));
  obs->H.setZero();
  obs->H.template block<3, 3>(0, kVel) = C_n_h;
  obs->H.template block<3, 3>(0, kAtt) = dvh_dpsi * J_psi_phi;
  obs->H(0, kScale) = -speed;
  obs->R = sigma_mps.cwiseProduct(sigma_mps).asDiagonal();
  return EskfStatus::Ok;
}

/// Zero-velocity observation while standing: h(x) = v_n, z = 0, dz = v_n, H = [0, I, 0 ...],
/// R = sigma^2 I (sigma_mps [m/s] > 0).
template <class Scalar>
EskfStatus zero_velocity_observation(const EskfNominal<Scalar>& x, detail::non_deduced_t<Scalar> sigma_mps,
                                     EskfObservation<Scalar, 3>* obs) {
  using std::isfinite;
  if (!(sigma_mps > Scalar(0)) || !isfinite(sigma_mps)) return EskfStatus::InvalidInput;
  obs->dz = x.ins.v_n_mps;
  obs->H.setZero();
  obs->H.template block<3, 3>(0, eskf::kVel).setIdentity();
  obs->R = Mat3<Scalar>::Identity() * (sigma_mps * sigma_mps);
  return EskfStatus::Ok;
}

/// Levelling observation of a phone at rest (not moving, not accelerating): its accelerometer reads
/// the reaction to gravity, f_meas = C_b_n^T [0, 0, g] + b_a + noise. h(x) = C_b_n^T [0, 0, g] + b_a,
/// z = f_meas [m/s^2] (body frame), dz = h(x_est) - z and, with C_true = (I - [phi]x) C_est and
/// b_a,true = b_a,est - dba, H = [0, 0, C_b_n^T [g_up]x, 0, I, 0]. It keeps the tilt right where the
/// velocity updates alone would let a large tilt error hide behind the accelerometer bias.
/// sigma_mps2 [m/s^2] > 0 covers the sensor noise and the hand's small accelerations.
template <class Scalar>
EskfStatus gravity_observation(const EskfNominal<Scalar>& x, const Vec3<detail::non_deduced_t<Scalar>>& f_meas_mps2,
                               detail::non_deduced_t<Scalar> sigma_mps2, EskfObservation<Scalar, 3>* obs) {
  using std::isfinite;
  if (!f_meas_mps2.allFinite() || !(sigma_mps2 > Scalar(0)) || !isfinite(sigma_mps2)) return EskfStatus::InvalidInput;
  const Vec3<Scalar> g_up(Scalar(0), Scalar(0), kStandardGravity_mps2<Scalar>);
  const Mat3<Scalar> C_n_b = x.ins.C_b_n.transpose();
  obs->dz = C_n_b * g_up + x.b_a - f_meas_mps2;
  obs->H.setZero();
  obs->H.template block<3, 3>(0, eskf::kAtt) = C_n_b * skew(g_up);
  obs->H.template block<3, 3>(0, eskf::kBa).setIdentity();
  obs->R = Mat3<Scalar>::Identity() * (sigma_mps2 * sigma_mps2);
  return EskfStatus::Ok;
}

/// Horizontal position fix from magnetic matching (Eq. 22): dz = r_pdr - r_mfm (east, north) [m],
/// H selects dr_x, dr_y; R_xy is the fix's 2 x 2 covariance [m^2] (e.g. the adaptive Eq. 23 noise).
template <class Scalar>
EskfStatus position_observation(const EskfNominal<Scalar>& x, const Vec2<detail::non_deduced_t<Scalar>>& r_mfm_xy_m,
                                const Eigen::Matrix<detail::non_deduced_t<Scalar>, 2, 2>& R_xy_m2,
                                EskfObservation<Scalar, 2>* obs) {
  if (!r_mfm_xy_m.allFinite() || !R_xy_m2.allFinite()) return EskfStatus::InvalidInput;
  obs->dz = x.ins.p_n_m.template head<2>() - r_mfm_xy_m;
  obs->H.setZero();
  obs->H.template block<2, 2>(0, eskf::kPos).setIdentity();
  obs->R = R_xy_m2;
  return EskfStatus::Ok;
}

/// Pose fix from magnetic matching: the horizontal position of Eq. 22 and the device heading the
/// match's rotation implies (the matched dtheta added to the PDR heading). dz = [r_pdr - r_mfm;
/// wrap(psi_pdr - psi_mfm)] ([m, m, rad]; psi of device_heading(): from east, counter-clockwise),
/// H = [I_2 on dr_xy; J_psi_phi on dphi]; R_pose is the fix's 3 x 3 covariance [m^2, m rad, rad^2]
/// (position and rotation of one match are correlated). DegenerateHeading where the device
/// heading is undefined.
template <class Scalar>
EskfStatus pose_observation(const EskfNominal<Scalar>& x, const Vec2<detail::non_deduced_t<Scalar>>& r_mfm_xy_m,
                            detail::non_deduced_t<Scalar> psi_mfm_rad,
                            const Mat3<detail::non_deduced_t<Scalar>>& R_pose, EskfObservation<Scalar, 3>* obs) {
  using std::isfinite;
  if (!r_mfm_xy_m.allFinite() || !isfinite(psi_mfm_rad) || !R_pose.allFinite()) return EskfStatus::InvalidInput;
  Scalar psi = Scalar(0);
  Eigen::Matrix<Scalar, 1, 3> J_psi_phi;
  if (!device_heading(x.ins.C_b_n, &psi, &J_psi_phi)) return EskfStatus::DegenerateHeading;
  obs->dz.template head<2>() = x.ins.p_n_m.template head<2>() - r_mfm_xy_m;
  obs->dz[2] = wrap_pi(psi - psi_mfm_rad);
  obs->H.setZero();
  obs->H.template block<2, 2>(0, eskf::kPos).setIdentity();
  obs->H.template block<1, 3>(2, eskf::kAtt) = J_psi_phi;
  obs->R = R_pose;
  return EskfStatus::Ok;
}

// ---------------------------------------------------------------------------------------------
// Accessors

/// Horizontal (east, north) position covariance [m^2].
template <class Scalar>
Eigen::Matrix<Scalar, 2, 2> position_covariance_xy(const Eskf<Scalar>& f) {
  return f.P.template block<2, 2>(eskf::kPos, eskf::kPos);
}
/// 3-D position covariance in n [m^2].
template <class Scalar>
Mat3<Scalar> position_covariance(const Eskf<Scalar>& f) {
  return f.P.template block<3, 3>(eskf::kPos, eskf::kPos);
}
/// Standard deviation [rad] of the device heading of device_heading() (first order through
/// J_psi_phi). Returns false (output untouched) where that heading is undefined.
template <class Scalar>
bool heading_sigma(const Eskf<Scalar>& f, Scalar* sigma_rad) {
  using std::sqrt;
  Scalar psi = Scalar(0);
  Eigen::Matrix<Scalar, 1, 3> J;
  if (!device_heading(f.nominal.ins.C_b_n, &psi, &J)) return false;
  const Scalar var = (J * f.P.template block<3, 3>(eskf::kAtt, eskf::kAtt) * J.transpose())(0, 0);
  *sigma_rad = sqrt(var > Scalar(0) ? var : Scalar(0));
  return true;
}

// ---------------------------------------------------------------------------------------------
// Explicit instantiation of the filter's heavy function templates for scalar S:
// MFM_ESKF_INSTANCES(extern, S) declares them, MFM_ESKF_INSTANCES(, S) defines them (in one unit).
#define MFM_ESKF_INSTANCES(EXTERN, S)                                                                       \
  EXTERN template EskfStatus eskf_predict<S>(Eskf<S>&, const Vec3<S>&, const Vec3<S>&, const Vec3<S>&,      \
                                             const Vec3<S>&, S, const EskfNoise<S>&, ErrorMat<S>*);         \
  EXTERN template EskfStatus eskf_nis<S, 2>(const Eskf<S>&, const EskfObservation<S, 2>&, S*);              \
  EXTERN template EskfStatus eskf_nis<S, 3>(const Eskf<S>&, const EskfObservation<S, 3>&, S*);              \
  EXTERN template EskfUpdateResult<S> eskf_update<S, 2>(Eskf<S>&, const EskfObservation<S, 2>&, S, unsigned); \
  EXTERN template EskfUpdateResult<S> eskf_update<S, 3>(Eskf<S>&, const EskfObservation<S, 3>&, S, unsigned);

// Compiled once in this project's own build, where MFM_EXTERN_TEMPLATES is defined; without it
// (an SDK including the headers) they are instantiated where used, as usual (docs/architecture.md,
// "Build").
#ifdef MFM_EXTERN_TEMPLATES
MFM_ESKF_INSTANCES(extern, float)
MFM_ESKF_INSTANCES(extern, double)
#endif

}  // namespace mfm
