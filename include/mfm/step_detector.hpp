#pragma once
/// @file step_detector.hpp
/// Step detection on a hand-held phone and the empirical step-length model of the PDR
/// (Section V-A, the L and t_k of Eqs. 15-16).
///
/// Detector. The magnitude of the specific force |f_b| does not depend on how the phone is held;
/// it rises above g once per step, when the supporting leg takes the body's weight. The detector
/// low-passes |f_b| (two cascaded first-order sections, cut-off `lowpass_hz`, rate independent:
/// each sample uses its own dt) and follows its slow mean (first-order, `mean_tau_s`); a step is a
/// peak of the low-passed signal at least `peak_threshold_mps2` above the mean, reached after the
/// signal fell at least `valley_threshold_mps2` below the mean since the previous step (hysteresis),
/// and at least `min_step_interval_s` after it. The step epoch t_k is the time of the peak sample.
///
/// Step-length model. Linear in the step frequency, L = a + b f with f = 1 / (t_k - t_{k-1}),
/// clamped to [min_length_m, max_length_m] (a common empirical model: longer steps come with a
/// faster cadence; see e.g. Renaudin et al. 2012, "Step length estimation using handheld inertial
/// sensors", Sensors 12(7)). The user's own scale is the filter's step-scale state s (Eq. 9): the
/// true step is s L. The defaults and which walks they were checked on are in docs/pdr.md.
///
/// Time: sample and step times are double seconds whatever the Scalar (a float time since boot
/// resolves only milliseconds); intervals are taken in double and cast to Scalar.
///
/// Core header: Eigen and the standard library only, no allocation, exceptions, I/O or threads.

#include <cmath>

#include "mfm/types.hpp"

namespace mfm {

template <class Scalar_>
struct StepDetectorParams {
  using Scalar = Scalar_;
  Scalar lowpass_hz = Scalar(3);               ///< cut-off of each of the two low-pass sections [Hz]
  Scalar mean_tau_s = Scalar(2);               ///< time constant of the slow mean of |f| [s]
  Scalar peak_threshold_mps2 = Scalar(0.35);   ///< a step's peak above the mean [m/s^2]
  Scalar valley_threshold_mps2 = Scalar(0.2);  ///< the dip below the mean that re-arms the detector [m/s^2]
  Scalar min_step_interval_s = Scalar(0.3);    ///< no two steps closer than this [s]
};

/// Result of one detector sample.
template <class Scalar>
struct StepEvent {
  bool step = false;            ///< a step was detected at this sample
  double t_s = 0.0;             ///< step epoch (time of the peak) [s], double whatever the Scalar
  Scalar interval_s = Scalar(0);///< time since the previous step [s]; 0 for the first step
  Scalar peak_mps2 = Scalar(0); ///< the peak above the mean [m/s^2]
};

/// Streaming step detector (see the file comment). Feed every accelerometer sample in time order.
template <class Scalar_>
class StepDetector {
 public:
  using Scalar = Scalar_;
  explicit StepDetector(const StepDetectorParams<Scalar>& params = {}) : p_(params) {}

  const StepDetectorParams<Scalar>& params() const { return p_; }

  /// Forgets all history (e.g. after a gap in the data).
  void reset() {
    initialised_ = false;
    have_last_step_ = false;
    armed_ = true;
  }

  /// One sample: time [s] (double; strictly increasing; a non-increasing time is ignored) and specific force
  /// f_b [m/s^2]. Returns whether a step ends at the previous sample (the peak is known one sample late).
  StepEvent<Scalar> push(double t_s, const Vec3<Scalar>& f_b_mps2) {
    using std::exp;
    StepEvent<Scalar> ev;
    const Scalar a = f_b_mps2.norm();
    if (!initialised_) {
      y1_ = y2_ = mean_ = a;
      prev_y_ = prev2_y_ = a;
      t_prev_ = t_s;
      initialised_ = true;
      return ev;
    }
    const double dt_s = t_s - t_prev_;
    if (!(dt_s > 0.0)) return ev;
    const Scalar dt = Scalar(dt_s);
    const Scalar tau_lp = Scalar(1) / (Scalar(2) * kPi<Scalar> * p_.lowpass_hz);
    const Scalar alpha = dt / (tau_lp + dt);
    y1_ += alpha * (a - y1_);
    y2_ += alpha * (y1_ - y2_);
    mean_ += (Scalar(1) - exp(-dt / p_.mean_tau_s)) * (y2_ - mean_);
    const Scalar d_prev = prev_y_ - mean_;
    if (!armed_ && y2_ - mean_ < -p_.valley_threshold_mps2) armed_ = true;
    // prev_y_ is a local maximum above the threshold: a step at t_prev_.
    if (armed_ && prev_y_ > prev2_y_ && prev_y_ >= y2_ && d_prev > p_.peak_threshold_mps2 &&
        (!have_last_step_ || t_prev_ - t_last_step_ >= double(p_.min_step_interval_s))) {
      ev.step = true;
      ev.t_s = t_prev_;
      ev.interval_s = have_last_step_ ? Scalar(t_prev_ - t_last_step_) : Scalar(0);
      ev.peak_mps2 = d_prev;
      t_last_step_ = t_prev_;
      have_last_step_ = true;
      armed_ = false;
    }
    prev2_y_ = prev_y_;
    prev_y_ = y2_;
    t_prev_ = t_s;
    return ev;
  }

  /// Whether a step has been detected since the last reset, and the time of the latest.
  bool has_step() const { return have_last_step_; }
  double last_step_time_s() const { return t_last_step_; }
  /// The low-passed |f| and its slow mean [m/s^2] (for diagnostics).
  Scalar filtered_mps2() const { return y2_; }
  Scalar mean_mps2() const { return mean_; }

 private:
  StepDetectorParams<Scalar> p_;
  bool initialised_ = false;
  bool have_last_step_ = false;
  bool armed_ = true;
  Scalar y1_ = Scalar(0), y2_ = Scalar(0), mean_ = Scalar(0);
  Scalar prev_y_ = Scalar(0), prev2_y_ = Scalar(0);
  double t_prev_ = 0.0, t_last_step_ = 0.0;
};
using StepDetectord = StepDetector<double>;
using StepDetectorf = StepDetector<float>;

/// Empirical step-length model L = a + b f (see the file comment).
template <class Scalar_>
struct StepLengthModel {
  using Scalar = Scalar_;
  Scalar a_m = Scalar(0.20);          ///< intercept [m]
  Scalar b_m_per_hz = Scalar(0.25);   ///< slope [m per step/s]
  Scalar min_length_m = Scalar(0.25);
  Scalar max_length_m = Scalar(1.10);
  Scalar min_interval_s = Scalar(0.3);  ///< a step interval outside [min, max] is not a walking step
  Scalar max_interval_s = Scalar(1.2);
  /// A gait is regular: a step says how fast the walker goes only when its interval and the
  /// previous step's are both walking intervals and the longer is at most this many times the
  /// shorter. A phone handled by a standing walker makes step-like peaks at irregular intervals,
  /// and one of them at a walking interval after another would set a walking speed that the INS
  /// then carries until the next step. 0: any walking interval gives the speed (no regularity
  /// test). Chosen on fold rep 01 of the IPIN walks (docs/pdr.md, "Step-length model").
  Scalar cadence_ratio_max = Scalar(1.5);

  /// Whether an interval [s] between two steps is one of continuous walking.
  bool is_walking_interval(Scalar interval_s) const {
    return interval_s >= min_interval_s && interval_s <= max_interval_s;
  }
  /// Whether a step with `interval_s` since the previous step, which came `prev_interval_s` after
  /// the one before it (0 or any non-walking interval if there was none), gives the walking speed:
  /// see cadence_ratio_max.
  bool is_regular_step(Scalar interval_s, Scalar prev_interval_s) const {
    if (!is_walking_interval(interval_s)) return false;
    if (!(cadence_ratio_max > Scalar(0))) return true;
    if (!is_walking_interval(prev_interval_s)) return false;
    const Scalar longer = interval_s > prev_interval_s ? interval_s : prev_interval_s;
    const Scalar shorter = interval_s > prev_interval_s ? prev_interval_s : interval_s;
    return longer <= cadence_ratio_max * shorter;
  }
  /// L [m] of a step that took `interval_s` (a walking interval).
  Scalar length_m(Scalar interval_s) const {
    const Scalar L = a_m + b_m_per_hz / interval_s;
    return L < min_length_m ? min_length_m : (L > max_length_m ? max_length_m : L);
  }
};

}  // namespace mfm
