#pragma once
/// @file foot_ins.hpp
/// Foot-mounted INS of the survey rig (the source of the P-POS survey poses): the phone's
/// mechanisation and error-state filter (ins.hpp, eskf.hpp: Eq. 8 nominal propagation, the Eq. 9
/// error state, the Eq. 11 transition, the Eqs. 12-14 Joseph update) driven by a foot IMU, with a
/// stance detector and zero-velocity updates (the "zero velocity when standing" observation of
/// Eqs. 15-16, here at every stance sample of the 200 Hz foot IMU).
///
/// Stance detector: SHOE, the stance-hypothesis optimal detector (the GLRT of Skog, Handel,
/// Nilsson, Rantakokko, "Zero-velocity detection - an algorithm evaluation", IEEE TBME 2010). Over
/// the last W samples (f_k, w_k) of specific force [m/s^2] and angular rate [rad/s] in the IMU's
/// body frame, with f_bar the window's mean specific force,
///   T = 1/W sum_k ( |f_k - g f_bar / |f_bar||^2 / sigma_a^2 + |w_k|^2 / sigma_g^2 ),
/// and the window is stance when T < gamma. The decision is causal (it belongs to the window that
/// ends at the newest sample), so a stance phase is recognised W - 1 samples after it began and
/// left as soon as the new swing samples raise T.
///
/// Zero-angular-rate update (an addition to the brief's ZUPT, on by default, see
/// FootInsParams::zaru_sigma_radps): in stance the foot does not rotate, so the gyroscope reads its
/// bias; observing that makes the gyro bias, and with it the heading drift, observable. A
/// zero-velocity update alone leaves the vertical gyro bias unobservable, and a turn-on bias of
/// 0.03 deg/s (the foot IMU class of sim/sensors.hpp) alone turns the heading by 35 deg in 20
/// minutes (docs/map_building.md, tuning). The zero-rate update assumes a foot that does not
/// rotate in stance, which a real foot approximates less well than the sim's.
///
/// Step-scale state: the foot INS has no step model, so the scale error state ds (eskf::kScale)
/// is unused: it starts with zero variance and has zero process noise (EskfNoise's
/// scale_rw_per_sqrts = 0), so no update ever moves it and it stays at s = 1.
///
/// Time: sample times are double whatever the Scalar, because a float time of a 20-minute walk
/// resolves only 0.1 ms, 2 % of the 5 ms sample interval; intervals are cast to Scalar.
///
/// Core header: Eigen and the standard library only, fixed-size storage (std::array ring buffer),
/// no heap allocation, no exceptions, I/O or threads. Functions return a status.

#include <array>
#include <cmath>

#include <Eigen/Core>

#include "mfm/alignment.hpp"
#include "mfm/eskf.hpp"
#include "mfm/frames.hpp"
#include "mfm/ins.hpp"
#include "mfm/types.hpp"

namespace mfm {

// ---------------------------------------------------------------------------------------------
// SHOE stance detector

/// Parameters of the SHOE detector, defaults for a 200 Hz foot-mounted MEMS IMU. sigma_a and
/// sigma_g weight the accelerometer and gyroscope terms of T against each other and against gamma;
/// they are not the sensor noise (the ICM-20602 class foot IMU of sim/sensors.hpp has about
/// 0.014 m/s^2 and 1e-3 rad/s per sample) but the weights and threshold of the OpenShoe
/// reference implementation of Skog et al. (sigma_a = 0.01 m/s^2, sigma_g = 0.1 deg/s,
/// gamma = 3e4; its window is 3 samples at 820 Hz). With them the pure-gyro threshold is
/// |w| < sigma_g sqrt(gamma) ~ 0.30 rad/s (17 deg/s) and the pure-accelerometer one
/// |f - g u| < sigma_a sqrt(gamma) ~ 1.7 m/s^2 (RMS over the window). The window, 5 samples
/// (25 ms), averages the noise and is short against the 0.4-0.7 s stance of walking; a causal
/// window recognises a stance phase W - 1 samples late (docs/map_building.md, tuning).
template <class Scalar_>
struct ShoeParams {
  using Scalar = Scalar_;
  int window = 5;                                   ///< W [samples], 1 ... kMaxWindow
  Scalar sigma_a_mps2 = Scalar(0.01);               ///< accelerometer noise weight [m/s^2]
  Scalar sigma_g_radps = Scalar(0.1) * kDegToRad<Scalar>;  ///< gyroscope noise weight [rad/s]
  Scalar gamma = Scalar(3e4);                       ///< threshold on T [-]
  Scalar gravity_mps2 = kStandardGravity_mps2<Scalar>;    ///< g of the test statistic [m/s^2]
};
using ShoeParamsd = ShoeParams<double>;
using ShoeParamsf = ShoeParams<float>;

/// SHOE over a fixed-capacity ring buffer of the last `window` samples (at most kMaxWindow).
template <class Scalar_, int kMaxWindow = 32>
class ShoeDetector {
  static_assert(kMaxWindow >= 1, "ShoeDetector needs a window of at least one sample");

 public:
  using Scalar = Scalar_;
  explicit ShoeDetector(const ShoeParams<Scalar>& params = ShoeParams<Scalar>()) : p_(params) {}

  /// Whether the parameters can be used: 1 <= window <= kMaxWindow, sigmas, gamma and g finite
  /// and > 0. push() never reports stance with invalid parameters.
  bool valid() const {
    using std::isfinite;
    return p_.window >= 1 && p_.window <= kMaxWindow && p_.sigma_a_mps2 > Scalar(0) && isfinite(p_.sigma_a_mps2) &&
           p_.sigma_g_radps > Scalar(0) && isfinite(p_.sigma_g_radps) && p_.gamma > Scalar(0) &&
           isfinite(p_.gamma) && p_.gravity_mps2 > Scalar(0) && isfinite(p_.gravity_mps2);
  }
  const ShoeParams<Scalar>& params() const { return p_; }

  /// Empties the window (after a gap in the data, for example).
  void reset() {
    count_ = 0;
    head_ = 0;
    statistic_ = Scalar(0);
    stance_ = false;
  }

  /// Adds one sample (body-frame specific force f_b [m/s^2], angular rate w_b [rad/s]) and returns
  /// whether the window ending at it is stance (T < gamma). Until the window holds `window`
  /// samples the answer is false and statistic() is 0. A non-finite sample is not added and
  /// returns false (the window keeps its samples).
  bool push(const Vec3<Scalar>& f_b_mps2, const Vec3<Scalar>& w_b_radps) {
    if (!valid() || !f_b_mps2.allFinite() || !w_b_radps.allFinite()) {
      stance_ = false;
      return false;
    }
    f_[static_cast<std::size_t>(head_)] = f_b_mps2;
    w_[static_cast<std::size_t>(head_)] = w_b_radps;
    head_ = (head_ + 1) % kMaxWindow;
    if (count_ < kMaxWindow) ++count_;
    if (count_ < p_.window) {
      statistic_ = Scalar(0);
      stance_ = false;
      return false;
    }
    const int W = p_.window;
    Vec3<Scalar> mean = Vec3<Scalar>::Zero();
    for (int k = 0; k < W; ++k) mean += f_[index(k)];
    mean /= Scalar(W);
    const Scalar mean_norm = mean.norm();
    if (!(mean_norm > Scalar(0))) {  // free fall in the window: surely not stance
      statistic_ = p_.gamma;
      stance_ = false;
      return false;
    }
    const Vec3<Scalar> g_dir = mean * (p_.gravity_mps2 / mean_norm);
    const Scalar inv_a2 = Scalar(1) / (p_.sigma_a_mps2 * p_.sigma_a_mps2);
    const Scalar inv_g2 = Scalar(1) / (p_.sigma_g_radps * p_.sigma_g_radps);
    Scalar sum = Scalar(0);
    for (int k = 0; k < W; ++k)
      sum += (f_[index(k)] - g_dir).squaredNorm() * inv_a2 + w_[index(k)].squaredNorm() * inv_g2;
    statistic_ = sum / Scalar(W);
    stance_ = statistic_ < p_.gamma;
    return stance_;
  }

  /// The test statistic T of the last full window (0 before the window has filled).
  Scalar statistic() const { return statistic_; }
  /// The last decision.
  bool stance() const { return stance_; }
  /// Samples held in the ring buffer (at most kMaxWindow; the window uses the newest `window`).
  int samples() const { return count_; }

 private:
  /// Ring position of the k-th sample of the current window, k = 0 (oldest) ... W-1 (newest).
  std::size_t index(int k) const {
    const int i = (head_ - p_.window + k + 2 * kMaxWindow) % kMaxWindow;
    return static_cast<std::size_t>(i);
  }

  ShoeParams<Scalar> p_;
  std::array<Vec3<Scalar>, static_cast<std::size_t>(kMaxWindow)> f_{};
  std::array<Vec3<Scalar>, static_cast<std::size_t>(kMaxWindow)> w_{};
  int head_ = 0;   // where the next sample goes
  int count_ = 0;  // samples held, <= kMaxWindow
  Scalar statistic_ = Scalar(0);
  bool stance_ = false;
};
using ShoeDetectord = ShoeDetector<double>;
using ShoeDetectorf = ShoeDetector<float>;

// ---------------------------------------------------------------------------------------------
// Foot INS

/// Process noise of the foot IMU for the filter (continuous densities, EskfNoise's units): the
/// foot IMU of sim/sensors.hpp (gyro 0.004 deg/s/sqrt(Hz), accelerometer 100 ug/sqrt(Hz), gyro bias
/// walk 3 deg/h/sqrt(s), accelerometer bias walk 5e-5 m/s^2/sqrt(s)), the white noises doubled to
/// cover the unmodelled scale-factor and misalignment errors (0.3 %) in the swing's fast motion.
/// Biases are random walks; the step scale is a constant that nothing observes (see the file
/// comment).
template <class Scalar>
EskfNoise<Scalar> foot_imu_noise() {
  EskfNoise<Scalar> n;
  n.gyro_arw_radps_per_sqrtHz = Scalar(1.4e-4);
  n.accel_vrw_mps2_per_sqrtHz = Scalar(2e-3);
  n.gyro_bias_rw_radps_per_sqrts = Scalar(1.5e-5);
  n.gyro_bias_tau_s = Scalar(0);
  n.accel_bias_rw_mps2_per_sqrts = Scalar(5e-5);
  n.accel_bias_tau_s = Scalar(0);
  n.scale_rw_per_sqrts = Scalar(0);
  return n;
}

/// Parameters of FootIns.
template <class Scalar_>
struct FootInsParams {
  using Scalar = Scalar_;
  ShoeParams<Scalar> shoe;                           ///< stance detector
  EskfNoise<Scalar> noise = foot_imu_noise<Scalar>();///< process noise (scale_rw must stay 0)
  Scalar zupt_sigma_mps = Scalar(0.01);              ///< zero-velocity update noise, per axis [m/s] > 0
  /// Zero-angular-rate update noise in stance, per axis [rad/s]; 0 disables the update (ZUPT only).
  /// The default is a little above the per-sample gyro noise of the foot IMU (~1e-3 rad/s).
  Scalar zaru_sigma_radps = Scalar(2e-3);
  double max_gap_s = 0.05;                           ///< longer sample intervals are gaps [s]
  /// Speed the foot may have had during a gap [m/s]: the velocity variance grows by its square,
  /// the position variance by (gap_speed * gap)^2 per axis (see FootIns::push).
  Scalar gap_speed_mps = Scalar(1.5);
};
using FootInsParamsd = FootInsParams<double>;
using FootInsParamsf = FootInsParams<float>;

/// Initial standard deviations of the error state (diagonal P at initialise()).
template <class Scalar_>
struct FootInsInitialSigmas {
  using Scalar = Scalar_;
  Scalar position_m = Scalar(0.01);                       ///< per axis [m]
  Scalar velocity_mps = Scalar(0.01);                     ///< per axis [m/s] (the foot at rest)
  Scalar tilt_rad = Scalar(0.003);                        ///< phi_x, phi_y [rad] (0.17 deg: levelling with a 0.02 m/s^2 bias)
  Scalar heading_rad = Scalar(0.5) * kDegToRad<Scalar>;   ///< phi_z [rad]
  Scalar gyro_bias_radps = Scalar(0.03) * kDegToRad<Scalar>;  ///< per axis [rad/s] (turn-on bias)
  Scalar accel_bias_mps2 = Scalar(0.02);                  ///< per axis [m/s^2]
};
using FootInsInitialSigmasd = FootInsInitialSigmas<double>;
using FootInsInitialSigmasf = FootInsInitialSigmas<float>;

enum class FootInsStatus {
  Ok,              ///< the sample was integrated (or started the integration)
  Gap,             ///< the interval since the previous sample was > max_gap_s or <= 0: not integrated
  InvalidInput,    ///< a non-finite time or sample: ignored
  NotInitialised   ///< initialise() has not succeeded
};

/// What push() did with one sample.
template <class Scalar>
struct FootInsStep {
  FootInsStatus status = FootInsStatus::NotInitialised;
  bool stance = false;          ///< SHOE declared the window ending at this sample stance
  bool zupt_applied = false;    ///< the zero-velocity (and angular-rate) update was accepted
  Scalar statistic = Scalar(0); ///< SHOE's T
};

/// Attitude of a foot IMU at rest (body axes of sim/walker.hpp: x toe, y left, z up when flat):
/// roll and pitch from the mean specific force f_b (align_at_rest's levelling), the ENU yaw of the
/// toe (the horizontal projection of C_b_n x_b, counter-clockwise from east) set to toe_yaw_rad.
/// Returns false (output untouched) when f_b is zero or not finite, when align_at_rest's levelled
/// device heading is undefined (an IMU rolled about +-45 deg about its toe axis with y_b - z_b
/// vertical: not a foot mounting) or the toe points (nearly) straight up or down.
template <class Scalar>
bool foot_attitude_at_rest(const Vec3<Scalar>& f_b_mps2, Scalar toe_yaw_rad, Mat3<Scalar>* C_b_n) {
  using std::atan2;
  Mat3<Scalar> C0;
  // Level with align_at_rest (its heading convention is the phone's; any heading serves, the yaw
  // of the toe replaces it below).
  if (!align_at_rest(f_b_mps2, Scalar(0), &C0)) return false;
  const Vec3<Scalar> x_n = C0.col(0);
  const Scalar rho2 = x_n.x() * x_n.x() + x_n.y() * x_n.y();
  if (!(rho2 >= Scalar(0.01))) return false;
  const Scalar yaw0 = atan2(x_n.y(), x_n.x());
  *C_b_n = so3_exp<Scalar>(Vec3<Scalar>(Scalar(0), Scalar(0), wrap_pi(toe_yaw_rad - yaw0))) * C0;
  return true;
}

/// ENU yaw [rad] of the toe axis x_b of a foot attitude (see foot_attitude_at_rest); false when the
/// toe points (nearly) vertically.
template <class Scalar>
bool foot_toe_yaw(const Mat3<Scalar>& C_b_n, Scalar* yaw_rad) {
  using std::atan2;
  const Vec3<Scalar> x_n = C_b_n.col(0);
  if (!(x_n.x() * x_n.x() + x_n.y() * x_n.y() >= Scalar(0.01))) return false;
  *yaw_rad = atan2(x_n.y(), x_n.x());
  return true;
}

/// The foot INS: Eq. 8 mechanisation through eskf_predict at every sample, SHOE, and ZUPT (plus
/// ZARU) updates with error injection at every stance sample.
template <class Scalar_>
class FootIns {
 public:
  using Scalar = Scalar_;
  using Params = FootInsParams<Scalar>;

  explicit FootIns(const Params& params = Params()) : p_(params), detector_(params.shoe) {}

  /// Whether the parameters can be used (detector valid, zupt sigma > 0, zaru sigma >= 0,
  /// max_gap_s > 0, gap speed >= 0, step-scale process noise 0, all finite).
  bool params_valid() const {
    using std::isfinite;
    return detector_.valid() && p_.zupt_sigma_mps > Scalar(0) && isfinite(p_.zupt_sigma_mps) &&
           p_.zaru_sigma_radps >= Scalar(0) && isfinite(p_.zaru_sigma_radps) && p_.max_gap_s > 0.0 &&
           isfinite(p_.max_gap_s) && p_.gap_speed_mps >= Scalar(0) && isfinite(p_.gap_speed_mps) &&
           p_.noise.scale_rw_per_sqrts == Scalar(0);
  }

  /// Starts the filter at time t_s [s] (the time the pose refers to) with position p_n_m [m],
  /// attitude C_b_n (a rotation), zero velocity (the foot at rest), zero biases, s = 1 and the
  /// diagonal covariance of `sig` (scale variance 0). The first sample pushed afterwards starts the
  /// integration; it should be at (or within a sample interval of) t_s. Counters are reset.
  /// Returns false (nothing changed) for invalid parameters, non-finite inputs, negative sigmas
  /// or a C_b_n that is not a rotation (|C C^T - I| > 1e-3, det <= 0).
  bool initialise(double t_s, const Vec3<Scalar>& p_n_m, const Mat3<Scalar>& C_b_n,
                  const FootInsInitialSigmas<Scalar>& sig = FootInsInitialSigmas<Scalar>());

  /// One foot IMU sample at t_s [s]: raw gyroscope w_meas [rad/s] and accelerometer f_meas
  /// [m/s^2] in the IMU body frame.
  /// - Interval dt = t_s - t_prev in (0, max_gap_s]: eskf_predict from the previous sample
  ///   (Eq. 8 nominal step, Eq. 11 covariance). Then SHOE; if stance, the zero-velocity update
  ///   (Eqs. 15-16's zero velocity, R = zupt_sigma^2 I) stacked with the zero-angular-rate update
  ///   (dz = w_meas - b_g, H = -I on the gyro bias, R = zaru_sigma^2 I) when zaru_sigma > 0,
  ///   one Joseph update (Eqs. 12-14), then eskf_inject.
  /// - A gap (dt > max_gap_s, or dt <= 0: a repeated or backward time): nothing is integrated
  ///   across it; the gap is counted, the detector's window is emptied, and the new sample becomes
  ///   the previous one with the state kept. For dt > max_gap_s the covariance is inflated for
  ///   the motion the filter did not see: velocity variance += gap_speed^2 and position variance
  ///   += (gap_speed dt)^2 per axis (dt <= 0: no time passed, no inflation). Status Gap.
  /// - The first sample after initialise() starts the integration (status Ok, nothing to predict).
  /// - Non-finite time or samples: ignored (InvalidInput), counted.
  FootInsStep<Scalar> push(double t_s, const Vec3<Scalar>& w_meas, const Vec3<Scalar>& f_meas);

  bool initialised() const { return initialised_; }
  const Params& params() const { return p_; }
  const Eskf<Scalar>& filter() const { return f_; }
  const ShoeDetector<Scalar>& detector() const { return detector_; }
  /// Time of the newest sample (of initialise() before the first one) [s].
  double time_s() const { return t_; }
  const Vec3<Scalar>& position() const { return f_.nominal.ins.p_n_m; }
  const Vec3<Scalar>& velocity() const { return f_.nominal.ins.v_n_mps; }
  const Mat3<Scalar>& C_b_n() const { return f_.nominal.ins.C_b_n; }
  const Vec3<Scalar>& gyro_bias() const { return f_.nominal.b_g; }
  const Vec3<Scalar>& accel_bias() const { return f_.nominal.b_a; }
  /// 3-D position covariance in n [m^2].
  Mat3<Scalar> position_covariance() const { return mfm::position_covariance(f_); }
  /// Samples accepted (integrated, started the integration, or after a gap).
  long samples() const { return samples_; }
  /// Samples that SHOE declared stance.
  long stance_epochs() const { return stance_epochs_; }
  /// Gaps met (intervals > max_gap_s or <= 0).
  long gaps() const { return gaps_; }
  /// Samples ignored as non-finite.
  long invalid_samples() const { return invalid_; }
  /// Stance updates that failed (innovation covariance not positive definite).
  long zupts_failed() const { return zupts_rejected_; }

 private:
  /// Zero-velocity update (with the zero-angular-rate update when enabled) and injection.
  bool stance_update(const Vec3<Scalar>& w_meas);

  Params p_;
  ShoeDetector<Scalar> detector_;
  Eskf<Scalar> f_;
  Vec3<Scalar> w_prev_ = Vec3<Scalar>::Zero(), f_prev_ = Vec3<Scalar>::Zero();
  double t_ = 0;
  bool have_prev_ = false, initialised_ = false;
  long samples_ = 0, stance_epochs_ = 0, gaps_ = 0, invalid_ = 0, zupts_rejected_ = 0;
};

// ---------------------------------------------------------------------------------------------
// FootIns's working members, defined out of the class body: not implicitly inline, so that the
// extern template declarations at the end of this header keep them out of every unit but one
// (docs/architecture.md, "Build").

template <class Scalar_>
bool FootIns<Scalar_>::initialise(double t_s, const Vec3<Scalar>& p_n_m, const Mat3<Scalar>& C_b_n,
                                  const FootInsInitialSigmas<Scalar>& sig) {
  using namespace eskf;
  using std::isfinite;
  if (!params_valid() || !isfinite(t_s) || !p_n_m.allFinite() || !C_b_n.allFinite()) return false;
  if (!((C_b_n * C_b_n.transpose() - Mat3<Scalar>::Identity()).cwiseAbs().maxCoeff() <= Scalar(1e-3)) ||
      !(C_b_n.determinant() > Scalar(0)))
    return false;
  const Scalar s[] = {sig.position_m, sig.velocity_mps, sig.tilt_rad, sig.heading_rad, sig.gyro_bias_radps,
                      sig.accel_bias_mps2};
  for (Scalar v : s)
    if (!(v >= Scalar(0)) || !isfinite(v)) return false;
  f_ = Eskf<Scalar>();
  f_.nominal.ins.p_n_m = p_n_m;
  f_.nominal.ins.v_n_mps.setZero();
  f_.nominal.ins.C_b_n = C_b_n;
  f_.P.setZero();
  f_.P.template block<3, 3>(kPos, kPos).diagonal().setConstant(sig.position_m * sig.position_m);
  f_.P.template block<3, 3>(kVel, kVel).diagonal().setConstant(sig.velocity_mps * sig.velocity_mps);
  f_.P(kAtt + 0, kAtt + 0) = sig.tilt_rad * sig.tilt_rad;  // phi is in n: x, y tilt, z heading
  f_.P(kAtt + 1, kAtt + 1) = sig.tilt_rad * sig.tilt_rad;
  f_.P(kAtt + 2, kAtt + 2) = sig.heading_rad * sig.heading_rad;
  f_.P.template block<3, 3>(kBg, kBg).diagonal().setConstant(sig.gyro_bias_radps * sig.gyro_bias_radps);
  f_.P.template block<3, 3>(kBa, kBa).diagonal().setConstant(sig.accel_bias_mps2 * sig.accel_bias_mps2);
  f_.P(kScale, kScale) = Scalar(0);  // the step scale is unused by the foot INS
  detector_.reset();
  t_ = t_s;
  have_prev_ = false;
  initialised_ = true;
  samples_ = stance_epochs_ = gaps_ = invalid_ = zupts_rejected_ = 0;
  return true;
}

template <class Scalar_>
auto FootIns<Scalar_>::push(double t_s, const Vec3<Scalar>& w_meas, const Vec3<Scalar>& f_meas) -> FootInsStep<Scalar> {
  using namespace eskf;
  using std::isfinite;
  FootInsStep<Scalar> out;
  if (!initialised_) return out;  // NotInitialised
  if (!isfinite(t_s) || !w_meas.allFinite() || !f_meas.allFinite()) {
    ++invalid_;
    out.status = FootInsStatus::InvalidInput;
    return out;
  }
  ++samples_;
  out.status = FootInsStatus::Ok;
  if (have_prev_) {
    const double dt = t_s - t_;
    if (!(dt > 0.0) || dt > p_.max_gap_s) {
      ++gaps_;
      out.status = FootInsStatus::Gap;
      detector_.reset();
      if (dt > 0.0) {
        const Scalar vg = p_.gap_speed_mps, pg = p_.gap_speed_mps * static_cast<Scalar>(dt);
        f_.P.template block<3, 3>(kVel, kVel).diagonal().array() += vg * vg;
        f_.P.template block<3, 3>(kPos, kPos).diagonal().array() += pg * pg;
      }
    } else {
      // Eq. 8 (nominal) and Eq. 11 (covariance) over the interval.
      if (eskf_predict(f_, w_prev_, f_prev_, w_meas, f_meas, static_cast<Scalar>(dt), p_.noise) !=
          EskfStatus::Ok) {
        ++invalid_;  // cannot happen after the checks above; kept as a guard
      }
    }
  }
  w_prev_ = w_meas;
  f_prev_ = f_meas;
  t_ = t_s;
  have_prev_ = true;

  // The detector sees the bias-corrected samples (the gyro term of T is then free of the bias).
  out.stance = detector_.push(Vec3<Scalar>(f_meas - f_.nominal.b_a), Vec3<Scalar>(w_meas - f_.nominal.b_g));
  out.statistic = detector_.statistic();
  if (out.stance) {
    ++stance_epochs_;
    out.zupt_applied = stance_update(w_meas);
  }
  return out;
}

template <class Scalar_>
bool FootIns<Scalar_>::stance_update(const Vec3<Scalar>& w_meas) {
  using namespace eskf;
  EskfObservation<Scalar, 3> zv;
  if (zero_velocity_observation(f_.nominal, p_.zupt_sigma_mps, &zv) != EskfStatus::Ok) return false;
  bool ok = false;
  if (p_.zaru_sigma_radps > Scalar(0)) {
    EskfObservation<Scalar, 6> obs;
    obs.dz.template head<3>() = zv.dz;
    obs.dz.template tail<3>() = w_meas - f_.nominal.b_g;  // the foot does not rotate in stance
    obs.H.setZero();
    obs.H.template topRows<3>() = zv.H;
    obs.H.template block<3, 3>(3, kBg) = -Mat3<Scalar>::Identity();
    obs.R.setZero();
    obs.R.template topLeftCorner<3, 3>() = zv.R;
    obs.R.template bottomRightCorner<3, 3>().diagonal().setConstant(p_.zaru_sigma_radps * p_.zaru_sigma_radps);
    ok = eskf_update(f_, obs).status == EskfStatus::Ok;
  } else {
    ok = eskf_update(f_, zv).status == EskfStatus::Ok;
  }
  if (!ok) {
    ++zupts_rejected_;
    return false;
  }
  eskf_inject(f_);
  return true;
}

using FootInsd = FootIns<double>;
using FootInsf = FootIns<float>;

// Compiled once in this project's own build (docs/architecture.md, "Build").
#ifdef MFM_EXTERN_TEMPLATES
extern template class FootIns<float>;
extern template class FootIns<double>;
#endif

}  // namespace mfm
