#pragma once
/// @file still_detector.hpp
/// Detector of a phone held still (the walker standing): the spread of the specific-force
/// magnitude and the angular rate are small over a short time. It gates the zero-velocity and
/// zero-angular-rate updates of the PDR (Section V-A: zero velocity when standing; gyro bias
/// while still) and the initial alignment.
///
/// Both statistics are exponentially weighted over `tau_s` (rate independent, no buffer):
/// sd_f = sqrt(E[|f|^2] - E[|f|]^2) and rms_w = sqrt(E[|w|^2]). The phone is still when
/// sd_f < acc_sd_max_mps2 and rms_w < gyro_rms_max_radps have held for `min_duration_s`.
/// A phone in a standing walker's hand is never perfectly still: the defaults accept the hand's
/// tremor and reject walking (docs/pdr.md gives the figures they were set from).
///
/// Time: sample times are double seconds whatever the Scalar (a float time since boot resolves
/// only milliseconds); intervals are taken in double and cast to Scalar for the averaging.
///
/// Core header: Eigen and the standard library only, no allocation, exceptions, I/O or threads.

#include <cmath>

#include "mfm/types.hpp"

namespace mfm {

template <class Scalar_>
struct StillDetectorParams {
  using Scalar = Scalar_;
  Scalar tau_s = Scalar(0.4);               ///< averaging time constant [s]
  Scalar acc_sd_max_mps2 = Scalar(0.4);     ///< spread of |f| below this [m/s^2]
  Scalar gyro_rms_max_radps = Scalar(0.25); ///< RMS angular rate below this [rad/s]
  Scalar min_duration_s = Scalar(0.4);      ///< both below for this long [s]
};

template <class Scalar_>
class StillDetector {
 public:
  using Scalar = Scalar_;
  explicit StillDetector(const StillDetectorParams<Scalar>& params = {}) : p_(params) {}
  const StillDetectorParams<Scalar>& params() const { return p_; }

  void reset() {
    n_ = 0;
    still_ = false;
    still_since_valid_ = false;
  }

  /// One sample at time t_s [s] (double) with specific force f_b [m/s^2] and angular rate w_b [rad/s].
  /// Returns whether the phone is still at this sample. A non-increasing time is ignored.
  bool push(double t_s, const Vec3<Scalar>& f_b_mps2, const Vec3<Scalar>& w_b_radps) {
    using std::exp;
    const Scalar a = f_b_mps2.norm(), w2 = w_b_radps.squaredNorm();
    if (n_ == 0) {
      m1_ = a;
      m2_ = a * a;
      w2_ = w2;
      t_prev_ = t_s;
      ++n_;
      return false;
    }
    const double dt_s = t_s - t_prev_;
    if (!(dt_s > 0.0)) return still_;
    const Scalar dt = Scalar(dt_s);
    const Scalar k = Scalar(1) - exp(-dt / p_.tau_s);
    m1_ += k * (a - m1_);
    m2_ += k * (a * a - m2_);
    w2_ += k * (w2 - w2_);
    t_prev_ = t_s;
    ++n_;
    const bool quiet = acc_sd_mps2() < p_.acc_sd_max_mps2 && gyro_rms_radps() < p_.gyro_rms_max_radps;
    if (!quiet) {
      still_since_valid_ = false;
      still_ = false;
    } else {
      if (!still_since_valid_) {
        still_since_t_ = t_s;
        still_since_valid_ = true;
      }
      still_ = t_s - still_since_t_ >= double(p_.min_duration_s);
    }
    return still_;
  }

  bool still() const { return still_; }
  /// Time [s] since when the current still period lasts (meaningful while still()).
  double still_since_s() const { return still_since_t_; }
  Scalar acc_sd_mps2() const {
    using std::sqrt;
    const Scalar v = m2_ - m1_ * m1_;
    return v > Scalar(0) ? sqrt(v) : Scalar(0);
  }
  Scalar gyro_rms_radps() const {
    using std::sqrt;
    return sqrt(w2_ > Scalar(0) ? w2_ : Scalar(0));
  }
  /// Exponentially weighted mean of |f| [m/s^2].
  Scalar acc_mean_mps2() const { return m1_; }

 private:
  StillDetectorParams<Scalar> p_;
  long n_ = 0;
  Scalar m1_ = Scalar(0), m2_ = Scalar(0), w2_ = Scalar(0);
  double t_prev_ = 0.0;
  bool still_ = false, still_since_valid_ = false;
  double still_since_t_ = 0.0;
};
using StillDetectord = StillDetector<double>;
using StillDetectorf = StillDetector<float>;

}  // namespace mfm
