#pragma once
/// @file mag_calibration.hpp
/// Magnetometer hard-iron bias auto-calibration from known attitudes (paper Section IV-B,
/// Eqs. 1-5), with a test of whether the attitudes make the bias observable at all.
///
/// Model (Eq. 1, read as a measurement model): m_i = C_n_b,i M + b + e_i, where m_i [uT] is the
/// raw magnetometer sample in the body frame, C_n_b,i = C_b_n,i^T the attitude of sample i, M [uT]
/// the mean field in n (ENU) over the walk, b [uT] the constant bias in b, and e_i the local field
/// anomalies plus noise, assumed to average to zero over the walk.
///
/// The paper's iteration is block coordinate descent on the linear least-squares problem in (M, b):
///   Eq. 2:  M_0 = mean(C_b_n,i m_i)
///   Eq. 3:  b_j = mean(m_i - C_n_b,i M_{j-1})  =  mean(m_i) - mean(C_b_n,i)^T M_{j-1}
///   Eq. 1:  M_j = mean(C_b_n,i (m_i - b_j))    =  mean(C_b_n,i m_i) - mean(C_b_n,i) b_j
///   Eq. 4:  stop when |M_j - M_{j-1}| < gamma (or after max_iterations)
///   Eq. 5:  B_n,i = C_b_n,i (m_i - b)           (the field of each sample; applied by the caller)
/// Both updates are linear in the samples, so they are run on three sums gathered in one pass
/// (mean(m_i), mean(C_b_n,i), mean(C_b_n,i m_i)); the result is the same as re-reading the samples.
///
/// Observability. With R = mean(C_b_n,i), the normal matrix of the problem divided by the sample
/// count is N = [[I, R], [R^T, I]] (because C C^T = I); its eigenvalues are 1 -+ sigma_j(R). The
/// problem is singular when sigma_max(R) = 1, i.e. when one body direction u maps to the same
/// n direction v in every sample: then (M + t v, b - t u) fits the data as well as (M, b) for all
/// t. This is the case of rotations about the vertical only (heading changes at constant roll and
/// pitch): v = up, u = the body's fixed up direction. A known vertical field component removes v =
/// up from the unknowns (sigma of the first two rows of R is used instead); a full reference
/// field removes M altogether (b = mean(m_i) - R^T M_ref, Eq. 3 in one step, always observable).
/// `conditioning` = lambda_min(N) = 1 - sigma_max(D R), D selecting the unknown components of M.
/// The coordinate descent contracts by sigma_max(D R)^2 per iteration, so the error left when
/// Eq. 4 stops is about gamma * sigma^2 / (1 - sigma^2).
/// By Cauchy-Schwarz the estimate's error along the weak direction is at most
/// rms(e_i) / sqrt(conditioning): `error_gain` = 1 / sqrt(conditioning) is that worst-case gain
/// (uT of bias or field error per uT rms of unmodelled anomaly). The set is declared observable
/// when conditioning >= options.min_conditioning (default 0.01: gain <= 10).
///
/// Core header: Eigen and the standard library only, no allocation, no exceptions, no I/O.

#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>

#include <Eigen/SVD>

#include "mfm/types.hpp"

namespace mfm {

/// What is known of the field in n beforehand.
enum class MagReference {
  kNone,      ///< nothing: M and b both estimated (Eqs. 2, 3, 1, 4)
  kVertical,  ///< the up component of M is known (options.vertical_n_uT); east, north estimated
  kFull,      ///< M is known (options.field_n_uT); b follows from Eq. 3 in one step
};

template <class Scalar>
struct MagCalibrationOptions {
  MagReference reference = MagReference::kNone;
  Scalar vertical_n_uT = Scalar(0);                    ///< known up component of M [uT] (kVertical)
  Vec3<Scalar> field_n_uT = Vec3<Scalar>::Zero();      ///< known M in n, ENU [uT] (kFull)
  Scalar gamma_uT = Scalar(1e-3);                      ///< Eq. 4 threshold on |M_j - M_{j-1}| [uT]
  int max_iterations = 1000;                           ///< each iteration is O(1) (on the sums)
  Scalar min_conditioning = Scalar(0.01);              ///< observable iff conditioning >= this
};

template <class Scalar>
struct MagCalibrationResult {
  Vec3<Scalar> bias_b_uT = Vec3<Scalar>::Zero();   ///< estimated bias b in the body frame [uT]
  Vec3<Scalar> field_n_uT = Vec3<Scalar>::Zero();  ///< estimated mean field M in n, ENU [uT]
  int iterations = 0;       ///< bias updates (Eq. 3) done
  bool converged = false;   ///< Eq. 4 met within max_iterations (always true for kFull)
  bool observable = false;  ///< conditioning >= min_conditioning; if false, bias and field are
                            ///< determined only up to t * (weak_field_n, -weak_bias_b): do not use
  Scalar conditioning = Scalar(0);  ///< lambda_min of the normalised normal matrix, in [0, 1]
  Scalar error_gain = Scalar(0);    ///< 1/sqrt(conditioning) (infinity when 0): see the file comment
  Vec3<Scalar> weak_field_n = Vec3<Scalar>::Zero();  ///< unit n direction v of the weakest mode
  Vec3<Scalar> weak_bias_b = Vec3<Scalar>::Zero();   ///< unit b direction u of the weakest mode
  Scalar residual_rms_uT = Scalar(0);  ///< rms |m_i - C_n_b,i M - b| over the samples
  std::size_t samples = 0;
};

/// One-pass sums of the samples; add() is allocation-free and can be fed a live stream.
template <class Scalar>
struct MagCalibrationAccumulator {
  std::size_t count = 0;
  Vec3<Scalar> sum_m = Vec3<Scalar>::Zero();      ///< sum m_i
  Mat3<Scalar> sum_C = Mat3<Scalar>::Zero();      ///< sum C_b_n,i
  Vec3<Scalar> sum_Cm = Vec3<Scalar>::Zero();     ///< sum C_b_n,i m_i
  Scalar sum_mm = Scalar(0);                      ///< sum |m_i|^2 (for the residual)

  /// Adds one sample: C_b_n a rotation matrix (body to ENU), m_b_uT the raw magnetometer [uT].
  void add(const Mat3<Scalar>& C_b_n, const Vec3<Scalar>& m_b_uT) {
    ++count;
    sum_m += m_b_uT;
    sum_C += C_b_n;
    sum_Cm += C_b_n * m_b_uT;
    sum_mm += m_b_uT.squaredNorm();
  }
};

/// Eqs. 1-5 on gathered sums. Never fails; count == 0 gives observable = false and zeros.
template <class Scalar>
MagCalibrationResult<Scalar> calibrate_mag_bias(const MagCalibrationAccumulator<Scalar>& acc,
                                                const MagCalibrationOptions<Scalar>& opt = {}) {
  using std::sqrt;
  MagCalibrationResult<Scalar> r;
  r.samples = acc.count;
  if (acc.count == 0) {
    r.error_gain = std::numeric_limits<Scalar>::infinity();
    return r;
  }
  const Scalar inv_k = Scalar(1) / Scalar(acc.count);
  const Vec3<Scalar> m_mean = acc.sum_m * inv_k;  // mean(m_i)
  const Mat3<Scalar> R = acc.sum_C * inv_k;       // mean(C_b_n,i)
  const Vec3<Scalar> Cm = acc.sum_Cm * inv_k;     // mean(C_b_n,i m_i)

  // Observability: singular values of D R, D selecting the unknown components of M.
  Mat3<Scalar> D = Mat3<Scalar>::Identity();
  if (opt.reference == MagReference::kVertical) D(2, 2) = Scalar(0);
  if (opt.reference == MagReference::kFull) D.setZero();
  const Mat3<Scalar> A = D * R;
  const Eigen::JacobiSVD<Mat3<Scalar>> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Scalar sigma_max = svd.singularValues()(0);
  r.conditioning = Scalar(1) - sigma_max;
  if (r.conditioning < Scalar(0)) r.conditioning = Scalar(0);  // rounding (a mean of rotations)
  r.error_gain = r.conditioning > Scalar(0) ? Scalar(1) / sqrt(r.conditioning)
                                           : std::numeric_limits<Scalar>::infinity();
  r.observable = r.conditioning >= opt.min_conditioning;
  if (opt.reference != MagReference::kFull) {
    r.weak_field_n = svd.matrixU().col(0);
    r.weak_bias_b = svd.matrixV().col(0);
  }

  Vec3<Scalar> M, b;
  if (opt.reference == MagReference::kFull) {
    M = opt.field_n_uT;
    b = m_mean - R.transpose() * M;  // Eq. 3 with the known field
    r.iterations = 1;
    r.converged = true;
  } else {
    M = Cm;  // Eq. 2
    if (opt.reference == MagReference::kVertical) M.z() = opt.vertical_n_uT;
    b = m_mean - R.transpose() * M;  // Eq. 3
    r.iterations = 1;
    while (r.iterations < opt.max_iterations) {
      Vec3<Scalar> M_next = Cm - R * b;  // Eq. 1 with the current bias
      if (opt.reference == MagReference::kVertical) M_next.z() = opt.vertical_n_uT;
      const Scalar step = (M_next - M).norm();
      M = M_next;
      b = m_mean - R.transpose() * M;  // Eq. 3
      ++r.iterations;
      if (step < opt.gamma_uT) {  // Eq. 4
        r.converged = true;
        break;
      }
    }
  }
  r.field_n_uT = M;
  r.bias_b_uT = b;

  // mean |m_i - C_n_b,i M - b|^2 expanded on the sums (C C^T = I).
  const Scalar ms = acc.sum_mm * inv_k + M.squaredNorm() + b.squaredNorm() - Scalar(2) * M.dot(Cm) -
                    Scalar(2) * b.dot(m_mean) + Scalar(2) * M.dot(R * b);
  r.residual_rms_uT = ms > Scalar(0) ? sqrt(ms) : Scalar(0);
  return r;
}

/// Eqs. 1-5 over n samples given by `sample(i) -> std::pair<Mat3<Scalar> C_b_n, Vec3<Scalar> m_b_uT>`
/// (i = 0 .. n-1, each called once). Scalar is named explicitly: calibrate_mag_bias<double>(n, f).
template <class Scalar, class SampleFn>
MagCalibrationResult<Scalar> calibrate_mag_bias(std::size_t n, SampleFn&& sample,
                                                const MagCalibrationOptions<Scalar>& opt = {}) {
  MagCalibrationAccumulator<Scalar> acc;
  for (std::size_t i = 0; i < n; ++i) {
    const std::pair<Mat3<Scalar>, Vec3<Scalar>> s = sample(i);
    acc.add(s.first, s.second);
  }
  return calibrate_mag_bias(acc, opt);
}

/// Eqs. 1-5 over arrays C_b_n[0..n) and m_b_uT[0..n).
template <class Scalar>
MagCalibrationResult<Scalar> calibrate_mag_bias(const Mat3<Scalar>* C_b_n, const Vec3<Scalar>* m_b_uT,
                                                std::size_t n, const MagCalibrationOptions<Scalar>& opt = {}) {
  MagCalibrationAccumulator<Scalar> acc;
  for (std::size_t i = 0; i < n; ++i) acc.add(C_b_n[i], m_b_uT[i]);
  return calibrate_mag_bias(acc, opt);
}

using MagCalibrationResultd = MagCalibrationResult<double>;
using MagCalibrationResultf = MagCalibrationResult<float>;
using MagCalibrationOptionsd = MagCalibrationOptions<double>;
using MagCalibrationOptionsf = MagCalibrationOptions<float>;

}  // namespace mfm
