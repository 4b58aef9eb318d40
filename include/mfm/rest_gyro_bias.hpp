#pragma once
/// @file rest_gyro_bias.hpp
/// The gyro bias of a phone held still in a standing walker's hand, from how the directions of
/// gravity and of the magnetic field drift once the gyro has taken the hand's motion out of them.
///
/// A hand is never at rest: over a second it turns by a few degrees and back, so the mean rate of
/// a still period says little about the bias (a phone after the OS's calibration has 0.002-0.01
/// rad/s; some IPIN 2023 phones read 0.05-0.09 rad/s before calibrating). But where the walker
/// stands both gravity and the field are fixed vectors. Over a segment starting at t0, R_g(t) =
/// prod exp(w_meas dt) carries each sample's body-frame direction u_b(t) back into the body frame
/// of t0. With w_meas = w + b_g and a small rotation, R_g(t) = R(t) exp([b_g]x (t - t0)), so
///     u_0(t) = R_g(t) u_b(t) = exp([b_g]x (t - t0)) u_0      =>      du_0/dt = b_g x u_0:
/// the gyro removes the hand's wobble, whatever it was, and what is left drifts at the bias. The
/// slopes s_g, s_f of the two directions (least squares over the segment's samples) give
///     [ w_g (I - g g^T) + w_f (I - f f^T) ] b_g = w_g g x s_g + w_f f x s_f,
/// g and f the mean directions, w = 1 / sigma_slope^2 with sigma_slope = sqrt(2) sigma / T for a
/// direction error sigma (gravity_sigma_rad: the hand's residual accelerations; field_sigma_rad:
/// the magnetometer's noise, a residual hard iron that does not turn with the field, and the
/// hand's few centimetres of travel through the field's gradients) over a segment of T seconds;
/// the inverse of that matrix is the observation's covariance (a 4 s segment: about 0.007 rad/s).
/// Gravity alone leaves the bias about gravity unseen: the field is what makes the heading part
/// observable. A segment is used only if the hand's rotation over it (the gyro's, less the bias's)
/// stays below max_rotation_rad
/// (the body-frame bias is then nearly constant along it) and gravity and the field are far enough
/// from parallel.
///
/// A still period yields one observation per segment_s, and one for its remainder if that lasted
/// min_segment_s (ending 0.5-1 s before the period did, so that the motion that ended it, seen late
/// by the still detector, is not in the fit).
///
/// Streaming use (pdr.hpp feeds it): push_magnetometer() with every magnetometer sample, push()
/// with every IMU epoch and whether the phone is still. Times are double seconds whatever the
/// Scalar (a float time since boot resolves only milliseconds); times within a segment are
/// taken relative to its start in double and cast to Scalar for the fits. Core header: fixed-size Eigen, no
/// allocation, exceptions, I/O or threads.

#include <Eigen/Geometry>
#include <cmath>

#include "mfm/frames.hpp"
#include "mfm/types.hpp"

namespace mfm {

template <class Scalar_>
struct RestGyroBiasParams {
  using Scalar = Scalar_;
  Scalar segment_s = Scalar(4.0);      ///< one observation per this much still time [s] ...
  Scalar min_segment_s = Scalar(2.0);  ///< ... or at the end of a still period at least this long
  Scalar settle_s = Scalar(0.5);       ///< a segment starts once still this long [s]
  Scalar snapshot_s = Scalar(0.5);     ///< the remainder ends at a snapshot this old or older [s]
  /// Error of a gravity direction [rad]: a still hand's accelerations of ~0.2 m/s^2.
  Scalar gravity_sigma_rad = Scalar(0.02);
  /// Error of a field direction [rad] (docs/pdr.md, tuning).
  Scalar field_sigma_rad = Scalar(0.02);
  Scalar max_rotation_rad = Scalar(20) * kDegToRad<Scalar>;            ///< larger turns: segment not used
  Scalar min_field_gravity_angle_rad = Scalar(15) * kDegToRad<Scalar>;  ///< conditioning
  Scalar max_mag_age_s = Scalar(0.25);  ///< the latest magnetometer sample must be this recent [s]
  int min_mag_samples = 10;             ///< per segment
};

/// One bias observation: w_meas = b_g + noise, noise covariance R [rad^2/s^2] (body frame).
template <class Scalar>
struct RestGyroBiasObservation {
  Vec3<Scalar> b_g_radps = Vec3<Scalar>::Zero();
  Mat3<Scalar> R_radps2 = Mat3<Scalar>::Zero();
  Scalar rotation_rad = Scalar(0);  ///< the hand's rotation over the segment
  Scalar duration_s = Scalar(0);
};

template <class Scalar_>
class RestGyroBias {
 public:
  using Scalar = Scalar_;
  explicit RestGyroBias(const RestGyroBiasParams<Scalar>& params = {}) : p_(params) {}
  const RestGyroBiasParams<Scalar>& params() const { return p_; }

  /// Discards the segment in progress, e.g. at a gap in the data.
  void reset() {
    quiet_ = false;
    segment_ = false;
  }

  /// One magnetometer sample (body frame, any unit) at t_s [s] (double); non-finite samples are ignored.
  void push_magnetometer(double t_s, const Vec3<Scalar>& m_b) {
    using std::isfinite;
    const Scalar n = m_b.norm();
    if (!isfinite(t_s) || !(n > Scalar(0)) || !isfinite(n)) return;
    t_mag_ = t_s;
    have_mag_ = true;
    if (segment_) cur_.field.add(Scalar(t_s - t0_), cur_.R_g * (m_b / n));
  }

  /// One IMU epoch at t_s [s] (double): raw angular rate w_b (mean over the interval dt_s since the previous
  /// epoch) and specific force f_b, with whether the phone is still. Returns true, filling *obs,
  /// when a segment completes.
  bool push(double t_s, Scalar dt_s, const Vec3<Scalar>& w_b_radps, const Vec3<Scalar>& f_b_mps2, bool still,
            RestGyroBiasObservation<Scalar>* obs) {
    const Scalar fn = f_b_mps2.norm();
    const bool mag_fresh = have_mag_ && t_s - t_mag_ <= double(p_.max_mag_age_s);
    if (!still || !mag_fresh || !(dt_s > Scalar(0)) || !(fn > Scalar(0)) || !w_b_radps.allFinite()) {
      quiet_ = false;
      if (!segment_) return false;
      segment_ = false;  // the remainder, up to a snapshot at least snapshot_s old
      return snap_[0].valid && snap_[0].t_s >= p_.min_segment_s && finish(snap_[0], obs);
    }
    if (!quiet_) {
      quiet_ = true;
      quiet_since_ = t_s;
    }
    if (!segment_) {
      if (t_s - quiet_since_ < double(p_.settle_s)) return false;
      start(t_s);
    } else {
      cur_.R_g = (cur_.R_g * so3_exp<Scalar>(w_b_radps * dt_s)).eval();
    }
    cur_.t_s = Scalar(t_s - t0_);
    cur_.gravity.add(cur_.t_s, cur_.R_g * (f_b_mps2 / fn));
    if (cur_.t_s >= next_snapshot_) {
      snap_[0] = snap_[1];
      snap_[1] = cur_;
      snap_[1].valid = true;
      next_snapshot_ = cur_.t_s + p_.snapshot_s;
    }
    if (cur_.t_s < p_.segment_s) return false;
    const bool ok = finish(cur_, obs);
    start(t_s);  // the next segment starts where this one ends: independent observations
    return ok;
  }

 private:
  /// Least-squares line through (t, v) samples.
  struct LineFit {
    Scalar n = Scalar(0), st = Scalar(0), stt = Scalar(0);
    Vec3<Scalar> sv = Vec3<Scalar>::Zero(), stv = Vec3<Scalar>::Zero();
    void add(Scalar t, const Vec3<Scalar>& v) {
      n += Scalar(1);
      st += t;
      stt += t * t;
      sv += v;
      stv += t * v;
    }
    Vec3<Scalar> mean() const { return sv / n; }
    bool slope(Vec3<Scalar>* s) const {
      const Scalar d = n * stt - st * st;
      if (!(n >= Scalar(3)) || !(d > Scalar(0))) return false;
      *s = (n * stv - st * sv) / d;
      return true;
    }
  };

  struct State {
    Scalar t_s = Scalar(0);  ///< since the segment's start
    Mat3<Scalar> R_g = Mat3<Scalar>::Identity();
    LineFit gravity, field;
    bool valid = false;
  };

  void start(double t_s) {
    segment_ = true;
    t0_ = t_s;
    cur_ = State();
    snap_[0] = snap_[1] = State();
    next_snapshot_ = p_.snapshot_s;
  }

  bool finish(const State& s, RestGyroBiasObservation<Scalar>* obs) const {
    using std::sin;
    if (!(s.t_s > Scalar(0)) || s.field.n < Scalar(p_.min_mag_samples)) return false;
    Vec3<Scalar> s_g, s_f;
    if (!s.gravity.slope(&s_g) || !s.field.slope(&s_f)) return false;
    const Vec3<Scalar> g = s.gravity.mean().normalized(), f = s.field.mean().normalized();
    if (!(g.cross(f).norm() >= sin(p_.min_field_gravity_angle_rad))) return false;
    const Scalar T = s.t_s;
    const Scalar w_g = T * T / (Scalar(2) * p_.gravity_sigma_rad * p_.gravity_sigma_rad);
    const Scalar w_f = T * T / (Scalar(2) * p_.field_sigma_rad * p_.field_sigma_rad);
    const Mat3<Scalar> I = Mat3<Scalar>::Identity();
    const Mat3<Scalar> M = w_g * (I - g * g.transpose()) + w_f * (I - f * f.transpose());
    const Vec3<Scalar> rhs = w_g * g.cross(s_g) + w_f * f.cross(s_f);
    bool invertible = false;
    Mat3<Scalar> M_inv;
    M.computeInverseWithCheck(M_inv, invertible);
    if (!invertible) return false;
    obs->b_g_radps = M_inv * rhs;
    // The hand's own rotation over the segment: the gyro's, less the bias's.
    const Scalar rotation = Eigen::AngleAxis<Scalar>(Mat3<Scalar>(s.R_g * so3_exp<Scalar>(-obs->b_g_radps * T))).angle();
    if (!(rotation <= p_.max_rotation_rad)) return false;
    obs->R_radps2 = Scalar(0.5) * (M_inv + M_inv.transpose());
    obs->rotation_rad = rotation;
    obs->duration_s = T;
    return obs->b_g_radps.allFinite();
  }

  RestGyroBiasParams<Scalar> p_;
  bool have_mag_ = false, quiet_ = false, segment_ = false;
  double t_mag_ = 0.0, quiet_since_ = 0.0, t0_ = 0.0;  ///< absolute times [s]
  Scalar next_snapshot_ = Scalar(0);                    ///< since the segment's start [s]
  State cur_, snap_[2];
};
using RestGyroBiasd = RestGyroBias<double>;
using RestGyroBiasf = RestGyroBias<float>;

}  // namespace mfm
