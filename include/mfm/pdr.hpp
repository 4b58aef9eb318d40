#pragma once
/// @file pdr.hpp
/// The INS-based pedestrian dead reckoning of a hand-held phone (Section V-A): the mechanisation
/// (Eq. 8) and the 16-state filter (eskf.hpp, Eqs. 9-14) driven sample by sample, with
///   - initial alignment: roll and pitch from the accelerometer once the phone is still
///     (alignment.hpp), heading from the caller (a rough prior if it comes from the phone itself,
///     heading_prior.hpp);
///   - pseudo-velocity at every detected step (Eqs. 15-16, in the device's level heading frame:
///     forward s L / (t_k - t_{k-1}), lateral 0, vertical 0, in a regular gait
///     (StepLengthModel::is_regular_step; an irregular step within a walk keeps the last regular
///     speed, the first walking interval after a pause is credited once the next step confirms
///     it); only the lateral and vertical parts on any other step (a handled phone's jolts);
///   - zero velocity and zero angular rate while still (the gyro bias is estimated there), and,
///     in a standing walker's hand, the gyro bias from the rotation the accelerometer and the
///     magnetometer see (rest_gyro_bias.hpp; feed push_magnetometer());
///   - an alignment made on the timeout (the phone never still) redone at the first still period;
///   - a weak bound on the velocity while the phone moves without steps (handled, not walked);
///   - gaps in the data reported and not integrated across;
///   - the hooks of the integration (Eq. 22): position fixes, position covariance, heading resets.
/// Every choice and default is documented in docs/pdr.md.
///
/// Streaming use: feed IMU epochs (imu_sync.hpp pairs the two sensor streams) to push() in time
/// order; read the state at any time. Times are double seconds whatever the Scalar (times counted
/// from boot reach 1e5 s, where a float resolves only ~8 ms): the epochs' and the stored times are
/// double, intervals are taken in double and cast to Scalar where they enter the filter, and the
/// duration parameters (Scalar) are compared with time differences in double. Core header: fixed-size Eigen, no allocation, exceptions,
/// I/O or threads on the per-sample path.

#include <cmath>

#include "mfm/alignment.hpp"
#include "mfm/eskf.hpp"
#include "mfm/frames.hpp"
#include "mfm/heading_prior.hpp"
#include "mfm/imu_sync.hpp"
#include "mfm/rest_gyro_bias.hpp"
#include "mfm/step_detector.hpp"
#include "mfm/still_detector.hpp"
#include "mfm/types.hpp"

namespace mfm {

/// The default process noise of the hand-held PDR (see PdrParams::noise).
template <class Scalar>
EskfNoise<Scalar> pdr_default_noise() {
  EskfNoise<Scalar> n;
  n.gyro_arw_radps_per_sqrtHz = Scalar(2e-3);
  n.accel_vrw_mps2_per_sqrtHz = Scalar(1.0);
  n.gyro_bias_rw_radps_per_sqrts = Scalar(5e-5);
  n.accel_bias_rw_mps2_per_sqrts = Scalar(1e-3);
  return n;
}

template <class Scalar_>
struct PdrParams {
  using Scalar = Scalar_;
  /// Process noise. The accelerometer's white noise is far above a phone's sensor noise: it stands
  /// for the motion of the hand relative to the walking body, which the pseudo-velocity model of
  /// Eqs. 15-16 leaves out (with the sensor's own 0.01 m/s^2/sqrt(Hz), the filter would trust the
  /// integrated velocity over the step model and drag the step scale away without any fix).
  EskfNoise<Scalar> noise = pdr_default_noise<Scalar>();
  StillDetectorParams<Scalar> still;
  StepDetectorParams<Scalar> step;
  StepLengthModel<Scalar> step_length;

  /// Pseudo-velocity noise (forward, lateral (left), vertical) [m/s] (Eq. 15's n_v).
  Vec3<Scalar> pseudo_velocity_sigma_mps = Vec3<Scalar>(Scalar(0.15), Scalar(0.10), Scalar(0.10));
  Scalar zero_velocity_sigma_mps = Scalar(0.03);  ///< velocity of a still hand [m/s]
  Scalar gravity_sigma_mps2 = Scalar(0.3);         ///< levelling while still: the hand's small accelerations [m/s^2]
  Scalar zero_rate_sigma_radps = Scalar(0.01);    ///< residual angular rate of a phone at rest [rad/s]
  /// Zero angular rate is applied only while the RMS rate stays below this [rad/s]: a phone at rest,
  /// not one in a standing walker's hand (whose slow turns it would mistake for gyro bias).
  Scalar zero_rate_gyro_rms_max_radps = Scalar(0.02);
  Scalar still_update_interval_s = Scalar(0.1);   ///< zero-velocity / zero-rate updates this often
  /// Gyro bias from still periods in a hand (rest_gyro_bias.hpp; needs push_magnetometer()).
  bool rest_gyro_bias = true;
  RestGyroBiasParams<Scalar> rest_bias;
  /// Whether the PDR's own updates (pseudo-velocity, zero velocity) may move the step scale. Off by default: without position fixes
  /// the scale is not observable, and the only thing tying it to the integrated velocity is the
  /// pseudo-velocity model itself, whose systematic errors (tilt, hand motion) would drag it; the
  /// scale is then a Schmidt consider state of these updates (eskf_update), learned from the
  /// position fixes of the matching (Eq. 22) through its correlation with position.
  bool scale_from_steps = false;
  /// Whether the PDR's own updates may turn the heading (the attitude error about the vertical).
  /// Off by default: the velocity they compare with the step model is the accelerometer's double
  /// integral, whose direction in a swaying hand is no better than the gyro's heading; on, the
  /// heading follows it and wanders (docs/pdr.md). The heading is then the gyro's, corrected by
  /// the position fixes of the matching only.
  bool heading_from_steps = false;
  /// Whether the PDR's own updates estimate the accelerometer bias. Off by default: at rest and in
  /// a hand-held walk a bias is indistinguishable from a tilt, and a phone's bias after the OS's
  /// calibration (~0.05 m/s^2) is far below the tilt errors a bias estimate would hide.
  bool accel_bias_from_steps = false;
  /// Whether the walking updates (pseudo-velocity, and the loose bound while moving) may move the
  /// gyro bias. Off by default: in a swaying hand they see the bias only through the tilt they
  /// drag, and the still periods (zero rate, rest_gyro_bias) and the fixes observe it directly.
  bool gyro_bias_from_steps = false;
  Scalar walking_timeout_s = Scalar(1.5);         ///< walking until this long after the last step
  /// Steps count only while the phone turns slower than this (RMS over the still detector's
  /// time constant) [rad/s]: a phone being handled (picked up, turned over) shakes like steps.
  Scalar walking_gyro_rms_max_radps = Scalar(1.5);
  /// While the phone moves without steps (handled, or steps missed), a loose bound on the velocity:
  /// zero velocity with this sigma [m/s], this often [s].
  Scalar moving_velocity_sigma_mps = Scalar(1.0);
  Scalar moving_update_interval_s = Scalar(1.0);
  Scalar max_gap_s = Scalar(0.25);                ///< a longer interval between epochs is a gap
  Scalar gap_velocity_sigma_mps = Scalar(1.5);    ///< what the walker may have done during a gap
  Scalar gap_rate_sigma_radps = Scalar(0.5);

  Scalar align_still_s = Scalar(0.5);     ///< align once still this long ...
  Scalar align_timeout_s = Scalar(10.0);  ///< ... or on the mean specific force after this long

  Scalar init_position_sigma_m = Scalar(0);  ///< the start defines the frame unless a fix says otherwise
  Scalar init_velocity_sigma_mps = Scalar(0.1);
  Scalar init_tilt_sigma_rad = Scalar(2) * kDegToRad<Scalar>;          ///< aligned while still
  Scalar init_tilt_sigma_moving_rad = Scalar(20) * kDegToRad<Scalar>;  ///< aligned on the timeout
  Scalar init_heading_sigma_rad = kPi<Scalar>;  ///< unknown unless the caller gives a heading
  /// Initial gyro bias sigma [rad/s]: covers a gyro the OS has not calibrated (docs/pdr.md, tuning).
  Scalar init_gyro_bias_sigma_radps = Scalar(1) * kDegToRad<Scalar>;
  Scalar init_accel_bias_sigma_mps2 = Scalar(0.1);
  Scalar init_scale_sigma = Scalar(0.1);
};

enum class PdrStatus {
  Ok,
  Aligning,      ///< not yet aligned: the state is not meaningful
  Gap,           ///< the interval since the previous epoch was a gap: not integrated
  InvalidInput   ///< non-finite epoch or time not increasing: ignored
};

enum class PdrMotion { Aligning, Still, Walking, Moving };

/// Result of one epoch.
template <class Scalar>
struct PdrEpochResult {
  PdrStatus status = PdrStatus::InvalidInput;
  PdrMotion motion = PdrMotion::Aligning;
  bool step = false;                  ///< a step was detected at this epoch
  bool forward_update = false;        ///< and its forward speed was used
  Scalar step_length_m = Scalar(0);   ///< L of the model for that step (before the scale)
};

struct PdrCounters {
  long epochs = 0;           ///< epochs integrated
  long steps = 0;            ///< steps detected (after alignment)
  long handled_steps = 0;    ///< step-like peaks ignored because the phone was being handled
  long forward_updates = 0;  ///< steps whose forward speed was used
  long caught_up_steps = 0;  ///< first steps after a pause credited once the next step confirmed the gait
  long still_updates = 0;
  long rest_bias_updates = 0;  ///< gyro bias observations at rest (rest_gyro_bias.hpp)
  long realignments = 0;       ///< timeout alignments redone at a still period
  long moving_updates = 0;
  long gaps = 0;
  double gap_time_s = 0;
  long invalid = 0;
};

template <class Scalar_>
class Pdr {
 public:
  using Scalar = Scalar_;

  explicit Pdr(const PdrParams<Scalar>& params = {})
      : p_(params),
        still_(params.still),
        steps_(params.step),
        rest_bias_(params.rest_bias),
        start_heading_sigma_(params.init_heading_sigma_rad) {}

  const PdrParams<Scalar>& params() const { return p_; }

  /// Sets the start: position p_n [m] and device heading [rad] with its sigma; used at alignment.
  /// Call before the first push (afterwards use set_position_xy / set_heading).
  void set_start(const Vec3<Scalar>& p_n_m, Scalar heading_rad, Scalar heading_sigma_rad) {
    start_p_ = p_n_m;
    start_heading_ = heading_rad;
    start_heading_sigma_ = heading_sigma_rad;
  }

  bool aligned() const { return aligned_; }
  const Eskf<Scalar>& filter() const { return f_; }
  Eskf<Scalar>& filter() { return f_; }
  const PdrCounters& counters() const { return counters_; }
  /// Time of the last epoch pushed [s] (double).
  double time_s() const { return prev_.t_s; }

  Vec3<Scalar> position_n_m() const { return f_.nominal.ins.p_n_m; }
  Eigen::Matrix<Scalar, 2, 2> position_covariance_xy_m2() const { return position_covariance_xy(f_); }
  Scalar step_scale() const { return f_.nominal.s; }
  /// Device heading [rad] (frames.hpp); false where undefined.
  bool heading_rad(Scalar* psi) const { return device_heading<Scalar>(f_.nominal.ins.C_b_n, psi); }
  bool heading_sigma_rad(Scalar* sigma) const { return heading_sigma(f_, sigma); }

  /// Odometry: the walk as the PDR's own increments made it, which the external corrections
  /// (position and pose fixes, set_position_xy, set_heading) leave untouched. Each epoch's
  /// horizontal displacement is added in the odometry frame, i.e. turned back by the heading the
  /// corrections have turned since reset_odometry(); a correction's own jump is not walking. The
  /// matching's observed profile (Eq. 17) is built on it, so it keeps the walk's shape.
  /// Odometry position [m] (x east, y north in the frame of reset_odometry()).
  const Vec2<Scalar>& odometry_xy_m() const { return odo_xy_m_; }
  /// Rotation from the filter's frame to the odometry frame: undoes the heading the corrections
  /// turned since reset_odometry() (identity until a correction turns it).
  const Mat3<Scalar>& odometry_rotation() const { return C_n_odo_; }
  /// The filter's attitude in the odometry frame, odometry_rotation() * C_b_n.
  Mat3<Scalar> odometry_C_b_n() const { return C_n_odo_ * f_.nominal.ins.C_b_n; }
  /// Starts the odometry at the current position with no rotation.
  void reset_odometry() {
    odo_xy_m_ = f_.nominal.ins.p_n_m.template head<2>();
    odo_last_xy_m_ = odo_xy_m_;
    C_n_odo_.setIdentity();
  }

  /// Resets the horizontal position to p_xy [m] with standard deviation sigma_m [m] (uncorrelated
  /// with the rest of the state), e.g. at the caller's initial fix.
  void set_position_xy(const Vec2<Scalar>& p_xy_m, Scalar sigma_m) {
    using namespace eskf;
    f_.nominal.ins.p_n_m.template head<2>() = p_xy_m;
    reset_states(kPos, 2, sigma_m);
    odo_last_xy_m_ = p_xy_m;  // a jump, not walking
  }

  /// Resets the step scale to s with standard deviation sigma (uncorrelated with the rest of the
  /// state), e.g. a re-spread hypothesis starting over from the walker's prior.
  void set_step_scale(Scalar s, Scalar sigma) {
    f_.nominal.s = s;
    reset_states(eskf::kScale, 1, sigma);
  }

  /// An external horizontal position fix (Eq. 22), e.g. from the magnetic matching: r_xy [m] with
  /// covariance R_xy [m^2]. A full update: unlike the PDR's own updates it may move every state,
  /// the step scale and the heading included (through their correlation with position).
  /// nis_gate > 0 rejects a fix inconsistent with the prediction (chi-square, 2 dof: 13.82 at
  /// 99.9 %). Before alignment nothing is done (InvalidInput).
  EskfUpdateResult<Scalar> apply_position_fix(const Vec2<Scalar>& r_xy_m, const Eigen::Matrix<Scalar, 2, 2>& R_xy_m2,
                                              Scalar nis_gate = Scalar(0));

  /// A pose fix from the matching: position r_xy [m] and device heading psi [rad] with their joint
  /// 3 x 3 covariance R_pose (eskf.hpp pose_observation()), in one full update. nis_gate > 0 gates
  /// on the position part alone (2 dof, as apply_position_fix()), so one gate serves both kinds of
  /// fix; pose_nis_gate > 0 also gates on the whole pose (3 dof: 16.27 at 99.9 %), which with
  /// the filter's position-heading correlation refuses a shift that the heading does not explain.
  /// A fix that passes is applied whole. The result's nis is that of the position part, gated or
  /// not; `pose_nis`, if given, receives the 3-dof one. Before alignment nothing is done
  /// (InvalidInput).
  EskfUpdateResult<Scalar> apply_pose_fix(const Vec2<Scalar>& r_xy_m, Scalar psi_rad, const Mat3<Scalar>& R_pose,
                                          Scalar nis_gate = Scalar(0), Scalar pose_nis_gate = Scalar(0),
                                          Scalar* pose_nis = nullptr);

  /// Turns the state about the vertical so that the device heading becomes `heading_rad`, with
  /// standard deviation sigma_rad about the vertical (uncorrelated with the rest). Velocity and
  /// attitude (and their covariance) turn with it; position stays. Returns false if the current
  /// heading is undefined (nothing changed). Before alignment it sets the start heading.
  bool set_heading(Scalar heading_rad, Scalar sigma_rad);

  /// One magnetometer sample (body frame, any unit; a constant bias is harmless while the phone
  /// barely turns), in time order with the IMU epochs: used only for the gyro bias at rest.
  void push_magnetometer(double t_s, const Vec3<Scalar>& m_b) { rest_bias_.push_magnetometer(t_s, m_b); }

  /// One IMU epoch (raw samples, body frame), in time order.
  PdrEpochResult<Scalar> push(const ImuEpoch<Scalar>& e);

 private:
  /// The heading before an external correction (end_correction() removes what it turned).
  struct Correction {
    bool have_heading = false;
    Scalar heading_rad = Scalar(0);
  };
  Correction begin_correction() const {
    Correction c;
    c.have_heading = device_heading<Scalar>(f_.nominal.ins.C_b_n, &c.heading_rad);
    return c;
  }
  /// After an applied correction: its jump is not walking, nor the heading it turned.
  void end_correction(const Correction& c) {
    odo_last_xy_m_ = f_.nominal.ins.p_n_m.template head<2>();
    Scalar psi_after = Scalar(0);
    if (c.have_heading && device_heading<Scalar>(f_.nominal.ins.C_b_n, &psi_after))
      C_n_odo_ = (C_n_odo_ * rotation_about_up(-wrap_pi(psi_after - c.heading_rad))).eval();
  }

  /// Makes error states [off, off + n) uncorrelated with the rest, each with standard deviation sigma.
  void reset_states(int off, int n, Scalar sigma) {
    for (int i = off; i < off + n; ++i) {
      f_.P.row(i).setZero();
      f_.P.col(i).setZero();
      f_.P(i, i) = sigma * sigma;
    }
  }

  /// As self_consider(), plus the gyro bias unless gyro_bias_from_steps: for the walking updates.
  unsigned walking_consider() const {
    unsigned m = self_consider();
    if (!p_.gyro_bias_from_steps)
      for (int i = 0; i < 3; ++i) m |= eskf::state_bit(eskf::kBg + i);
    return m;
  }

  /// States the PDR's own updates (steps, still, moving) must not move: the step scale, unless
  /// scale_from_steps (see PdrParams).
  unsigned self_consider() const {
    unsigned m = (p_.scale_from_steps ? 0u : eskf::state_bit(eskf::kScale)) |
                 (p_.heading_from_steps ? 0u : eskf::state_bit(eskf::kAtt + 2));
    if (!p_.accel_bias_from_steps)
      for (int i = 0; i < 3; ++i) m |= eskf::state_bit(eskf::kBa + i);
    return m;
  }

  void align_step(const ImuEpoch<Scalar>& e, bool still);

  /// The gyro bias seen at rest (rest_gyro_bias.hpp): w_meas = b_g + noise, as the zero-rate update.
  void rest_bias_update(const RestGyroBiasObservation<Scalar>& o) {
    // Not gated: against the prior of a calibrated gyro, the bias of one that is not would fail
    // any gate (docs/pdr.md, tuning).
    if (gyro_bias_update(o.b_g_radps, o.R_radps2)) ++counters_.rest_bias_updates;
  }

  /// The gyro measures its bias, b_meas = b_g + noise of covariance R: h(x) = b_g,
  /// dz = b_g_est - b_meas, H = d(b_g_est)/d(dbg) = +I (dx = estimate - truth). Ungated.
  bool gyro_bias_update(const Vec3<Scalar>& b_meas_radps, const Mat3<Scalar>& R_radps2);

  /// Redoes an alignment made on the timeout once the phone has been still for align_still_s:
  /// roll and pitch from the mean specific force of the still period, the heading kept, the tilt
  /// uncertainty that of an alignment at rest (the timeout's tilt may be off by tens of degrees,
  /// far outside what the levelling update's linearisation can mend).
  void realign();

  void still_updates(const ImuEpoch<Scalar>& e);

  /// Pseudo-velocity (Eqs. 15-16) with the speed of the walk's latest regular step, or only its
  /// lateral and vertical rows when the step gave no speed (see push()).
  void pseudo_velocity_update(PdrEpochResult<Scalar>* r);

  void handle_gap(double dt_s);

  /// Adds the walk of the pending first step (see push()) over `interval_s` to the position: a
  /// known displacement, the covariance unchanged.
  void catch_up_pending_step(Scalar interval_s);

  PdrParams<Scalar> p_;
  StillDetector<Scalar> still_;
  StepDetector<Scalar> steps_;
  RestGyroBias<Scalar> rest_bias_;
  Eskf<Scalar> f_;
  PdrCounters counters_;

  Vec3<Scalar> start_p_ = Vec3<Scalar>::Zero();
  Scalar start_heading_ = Scalar(0);
  Scalar start_heading_sigma_;

  ImuEpoch<Scalar> prev_;
  bool have_prev_ = false;
  bool aligned_ = false;
  bool have_align_ = false;
  bool provisional_alignment_ = false;  ///< aligned on the timeout: redo at the first still period
  Vec3<Scalar> still_f_mean_ = Vec3<Scalar>::Zero();  ///< mean specific force over align_still_s
  double align_t0_ = 0.0;
  Vec3<Scalar> f_mean_ = Vec3<Scalar>::Zero(), w_mean_ = Vec3<Scalar>::Zero();
  bool have_step_ = false;
  bool have_speed_ = false;  ///< the latest step gave a speed (a walk in a regular gait goes on)
  double last_step_t_ = 0.0;
  Scalar step_L_ = Scalar(0), step_T_ = Scalar(1);
  Scalar prev_step_interval_s_ = Scalar(0);  ///< the latest step's interval (0: none since the start or a gap)
  /// The first walking interval after a pause, held until the next step confirms a regular gait
  /// (0: none) and its step length.
  Scalar pending_T_ = Scalar(0), pending_L_ = Scalar(0);
  double last_still_update_t_ = 0.0, last_moving_update_t_ = 0.0;
  Vec2<Scalar> odo_xy_m_ = Vec2<Scalar>::Zero();       ///< odometry position (see odometry_xy_m())
  Vec2<Scalar> odo_last_xy_m_ = Vec2<Scalar>::Zero();  ///< filter position after the last epoch or correction
  Mat3<Scalar> C_n_odo_ = Mat3<Scalar>::Identity();   ///< filter frame to odometry frame
};

// ---------------------------------------------------------------------------------------------
// Pdr's working members, defined out of the class body: not implicitly inline, so that the
// extern template declarations at the end of this header keep them out of every unit but one
// (docs/architecture.md, "Build").

template <class Scalar_>
auto Pdr<Scalar_>::apply_position_fix(const Vec2<Scalar>& r_xy_m, const Eigen::Matrix<Scalar, 2, 2>& R_xy_m2,
                                      Scalar nis_gate) -> EskfUpdateResult<Scalar> {
  EskfUpdateResult<Scalar> r;
  if (!aligned_) return r;
  EskfObservation<Scalar, 2> obs;
  if ((r.status = position_observation(f_.nominal, r_xy_m, R_xy_m2, &obs)) != EskfStatus::Ok) return r;
  const Correction c = begin_correction();
  r = eskf_update(f_, obs, nis_gate);
  if (r.status == EskfStatus::Ok) {
    eskf_inject(f_);
    end_correction(c);
  }
  return r;
}

template <class Scalar_>
auto Pdr<Scalar_>::apply_pose_fix(const Vec2<Scalar>& r_xy_m, Scalar psi_rad, const Mat3<Scalar>& R_pose,
                                  Scalar nis_gate, Scalar pose_nis_gate, Scalar* pose_nis) -> EskfUpdateResult<Scalar> {
  EskfUpdateResult<Scalar> r;
  if (!aligned_) return r;
  EskfObservation<Scalar, 3> obs;
  if ((r.status = pose_observation(f_.nominal, r_xy_m, psi_rad, R_pose, &obs)) != EskfStatus::Ok) return r;
  EskfObservation<Scalar, 2> pos;
  pos.dz = obs.dz.template head<2>();
  pos.H = obs.H.template topRows<2>();
  pos.R = R_pose.template topLeftCorner<2, 2>();
  Scalar nis_position = Scalar(0), nis_pose = Scalar(0);
  if ((r.status = eskf_nis(f_, pos, &nis_position)) != EskfStatus::Ok) return r;
  if ((r.status = eskf_nis(f_, obs, &nis_pose)) != EskfStatus::Ok) return r;
  r.nis = nis_position;
  if (pose_nis) *pose_nis = nis_pose;
  if ((nis_gate > Scalar(0) && !(nis_position <= nis_gate)) || (pose_nis_gate > Scalar(0) && !(nis_pose <= pose_nis_gate))) {
    ++f_.updates_rejected;
    r.status = EskfStatus::Rejected;
    return r;
  }
  const Correction c = begin_correction();
  r.status = eskf_update(f_, obs).status;
  if (r.status == EskfStatus::Ok) {
    eskf_inject(f_);
    end_correction(c);
  }
  return r;
}

template <class Scalar_>
bool Pdr<Scalar_>::set_heading(Scalar heading_rad, Scalar sigma_rad) {
  using namespace eskf;
  if (!aligned_) {
    start_heading_ = heading_rad;
    start_heading_sigma_ = sigma_rad;
    return true;
  }
  Scalar psi0 = Scalar(0);
  if (!device_heading<Scalar>(f_.nominal.ins.C_b_n, &psi0)) return false;
  const Mat3<Scalar> R = rotation_about_up(wrap_pi(heading_rad - psi0));
  f_.nominal.ins.C_b_n = (R * f_.nominal.ins.C_b_n).eval();
  f_.nominal.ins.v_n_mps = (R * f_.nominal.ins.v_n_mps).eval();
  ErrorMat<Scalar> T = ErrorMat<Scalar>::Identity();
  T.template block<3, 3>(kVel, kVel) = R;
  T.template block<3, 3>(kAtt, kAtt) = R;
  f_.P = mul(mul(T, f_.P), T.transpose());
  reset_states(kAtt + 2, 1, sigma_rad);
  C_n_odo_ = (C_n_odo_ * rotation_about_up(-wrap_pi(heading_rad - psi0))).eval();
  return true;
}

template <class Scalar_>
auto Pdr<Scalar_>::push(const ImuEpoch<Scalar>& e) -> PdrEpochResult<Scalar> {
  using std::isfinite;
  PdrEpochResult<Scalar> r;
  if (!isfinite(e.t_s) || !e.w_b_radps.allFinite() || !e.f_b_mps2.allFinite() ||
      (have_prev_ && !(e.t_s > prev_.t_s))) {
    ++counters_.invalid;
    return r;  // InvalidInput
  }
  if (have_prev_ && e.t_s - prev_.t_s > double(p_.max_gap_s)) {
    handle_gap(e.t_s - prev_.t_s);
    prev_ = e;
    r.status = PdrStatus::Gap;
    r.motion = aligned_ ? PdrMotion::Moving : PdrMotion::Aligning;
    return r;
  }
  const bool still = still_.push(e.t_s, e.f_b_mps2, e.w_b_radps);
  const StepEvent<Scalar> step = steps_.push(e.t_s, e.f_b_mps2);
  if (!aligned_) {
    r.status = PdrStatus::Aligning;
    align_step(e, still);
    prev_ = e;
    have_prev_ = true;
    return r;
  }
  const Scalar dt = Scalar(e.t_s - prev_.t_s);
  eskf_predict(f_, prev_.w_b_radps, prev_.f_b_mps2, e.w_b_radps, e.f_b_mps2, dt, p_.noise);
  const Vec3<Scalar> w_mean_b = Scalar(0.5) * (prev_.w_b_radps + e.w_b_radps);
  prev_ = e;
  ++counters_.epochs;
  r.status = PdrStatus::Ok;

  if (step.step && still_.gyro_rms_radps() > p_.walking_gyro_rms_max_radps) {
    ++counters_.handled_steps;  // the phone is being handled, not carried by a walker
  } else if (step.step) {
    ++counters_.steps;
    r.step = true;
    last_step_t_ = step.t_s;
    have_step_ = true;
    // A regular step gives its speed; an irregular one at a walking interval within a walk (a
    // missed or doubled peak) keeps the walk's last regular speed; any other step gives none.
    const bool regular = p_.step_length.is_regular_step(step.interval_s, prev_step_interval_s_);
    have_speed_ = regular || (have_speed_ && p_.step_length.is_walking_interval(step.interval_s));
    // The first walking interval after a pause waits for the next step to confirm the gait; once
    // it has, the walk it would have carried the INS over (its speed for the confirming step's
    // interval, forward in the level heading frame) is added to the position.
    if (regular && pending_T_ > Scalar(0)) catch_up_pending_step(step.interval_s);
    pending_T_ = Scalar(0);
    if (!have_speed_ && p_.step_length.is_walking_interval(step.interval_s) &&
        !p_.step_length.is_walking_interval(prev_step_interval_s_)) {
      pending_T_ = step.interval_s;
      pending_L_ = p_.step_length.length_m(step.interval_s);
    }
    prev_step_interval_s_ = step.interval_s;
    if (regular) {
      step_T_ = step.interval_s;
      step_L_ = p_.step_length.length_m(step.interval_s);
    }
  }
  if (p_.rest_gyro_bias) {
    RestGyroBiasObservation<Scalar> rb;
    // The hand need only be quiet (the specific force steady), not still by the gyro too: a
    // gyro with a large bias reads above the still detector's rate bound however still it is.
    const bool quiet = still_.acc_sd_mps2() < p_.still.acc_sd_max_mps2;
    if (rest_bias_.push(e.t_s, dt, w_mean_b, e.f_b_mps2, quiet, &rb)) rest_bias_update(rb);
  }
  if (provisional_alignment_) {
    using std::exp;
    if (!still) still_f_mean_ = e.f_b_mps2;  // the mean of the current still period only
    else still_f_mean_ += (Scalar(1) - exp(-dt / p_.align_still_s)) * (e.f_b_mps2 - still_f_mean_);
    if (still && e.t_s - still_.still_since_s() >= double(p_.align_still_s)) realign();
  }
  if (still) {
    r.motion = PdrMotion::Still;
    if (e.t_s - last_still_update_t_ >= double(p_.still_update_interval_s)) {
      still_updates(e);
      last_still_update_t_ = e.t_s;
    }
  } else if (have_step_ && e.t_s - last_step_t_ <= double(p_.walking_timeout_s)) {
    r.motion = PdrMotion::Walking;
    if (r.step) pseudo_velocity_update(&r);  // at the steps only, as the paper's step-rate PDR
  } else {
    r.motion = PdrMotion::Moving;
    if (e.t_s - last_moving_update_t_ >= double(p_.moving_update_interval_s)) {
      EskfObservation<Scalar, 3> obs;
      if (zero_velocity_observation(f_.nominal, p_.moving_velocity_sigma_mps, &obs) == EskfStatus::Ok &&
          eskf_update(f_, obs, Scalar(0), walking_consider()).status == EskfStatus::Ok) {
        eskf_inject(f_);
        ++counters_.moving_updates;
      }
      last_moving_update_t_ = e.t_s;
    }
  }
  const Vec2<Scalar> p_xy = f_.nominal.ins.p_n_m.template head<2>();
  odo_xy_m_ += C_n_odo_.template topLeftCorner<2, 2>() * (p_xy - odo_last_xy_m_);
  odo_last_xy_m_ = p_xy;
  return r;
}

template <class Scalar_>
void Pdr<Scalar_>::align_step(const ImuEpoch<Scalar>& e, bool still) {
  using std::exp;
  if (!have_align_) {
    align_t0_ = e.t_s;
    f_mean_ = e.f_b_mps2;
    w_mean_ = e.w_b_radps;
    have_align_ = true;
  } else {
    const Scalar k = Scalar(1) - exp(-Scalar(e.t_s - prev_.t_s) / p_.align_still_s);
    f_mean_ += k * (e.f_b_mps2 - f_mean_);
    w_mean_ += k * (e.w_b_radps - w_mean_);
  }
  const bool settled = still && e.t_s - still_.still_since_s() >= double(p_.align_still_s);
  if (!settled && e.t_s - align_t0_ < double(p_.align_timeout_s)) return;
  Mat3<Scalar> C;
  if (!align_at_rest<Scalar>(f_mean_, start_heading_, &C)) {
    align_t0_ = e.t_s;  // e.g. screen facing down: align on a later sample
    return;
  }
  using namespace eskf;
  f_.nominal = EskfNominal<Scalar>();
  f_.nominal.ins.p_n_m = start_p_;
  f_.nominal.ins.C_b_n = C;
  // At rest (not merely in a still hand) the mean rate is the gyro bias; otherwise start from 0.
  if (settled && still_.gyro_rms_radps() <= p_.zero_rate_gyro_rms_max_radps) f_.nominal.b_g = w_mean_;
  f_.dx.setZero();
  f_.P.setZero();
  const auto set_block = [this](int off, int n, Scalar sigma) {
    for (int i = off; i < off + n; ++i) f_.P(i, i) = sigma * sigma;
  };
  set_block(kPos, 3, p_.init_position_sigma_m);
  set_block(kVel, 3, p_.init_velocity_sigma_mps);
  set_block(kAtt, 2, settled ? p_.init_tilt_sigma_rad : p_.init_tilt_sigma_moving_rad);
  set_block(kAtt + 2, 1, start_heading_sigma_);
  set_block(kBg, 3, p_.init_gyro_bias_sigma_radps);
  set_block(kBa, 3, p_.init_accel_bias_sigma_mps2);
  set_block(kScale, 1, p_.init_scale_sigma);
  aligned_ = true;
  provisional_alignment_ = !settled;
  still_f_mean_ = f_mean_;
  last_still_update_t_ = last_moving_update_t_ = e.t_s;
}

template <class Scalar_>
bool Pdr<Scalar_>::gyro_bias_update(const Vec3<Scalar>& b_meas_radps, const Mat3<Scalar>& R_radps2) {
  using namespace eskf;
  EskfObservation<Scalar, 3> zr;
  zr.dz = f_.nominal.b_g - b_meas_radps;
  zr.H.setZero();
  zr.H.template block<3, 3>(0, kBg).setIdentity();
  zr.R = R_radps2;
  if (eskf_update(f_, zr, Scalar(0), self_consider()).status != EskfStatus::Ok) return false;
  eskf_inject(f_);
  return true;
}

template <class Scalar_>
void Pdr<Scalar_>::realign() {
  using namespace eskf;
  provisional_alignment_ = false;
  Scalar psi = Scalar(0);
  Mat3<Scalar> C;
  if (!device_heading<Scalar>(f_.nominal.ins.C_b_n, &psi) || !align_at_rest<Scalar>(still_f_mean_, psi, &C)) return;
  f_.nominal.ins.C_b_n = C;
  f_.nominal.ins.v_n_mps.setZero();
  reset_states(kAtt, 2, p_.init_tilt_sigma_rad);
  reset_states(kVel, 3, p_.zero_velocity_sigma_mps);
  ++counters_.realignments;
}

template <class Scalar_>
void Pdr<Scalar_>::still_updates(const ImuEpoch<Scalar>& e) {
  using namespace eskf;
  EskfObservation<Scalar, 3> zv;
  if (zero_velocity_observation(f_.nominal, p_.zero_velocity_sigma_mps, &zv) == EskfStatus::Ok &&
      eskf_update(f_, zv, Scalar(0), self_consider()).status == EskfStatus::Ok) {
    eskf_inject(f_);
    ++counters_.still_updates;
  }
  // Levelling: the accelerometer of a still phone reads the reaction to gravity.
  EskfObservation<Scalar, 3> lev;
  if (gravity_observation(f_.nominal, e.f_b_mps2, p_.gravity_sigma_mps2, &lev) == EskfStatus::Ok &&
      eskf_update(f_, lev, Scalar(0), self_consider()).status == EskfStatus::Ok)
    eskf_inject(f_);
  if (still_.gyro_rms_radps() > p_.zero_rate_gyro_rms_max_radps) return;
  // Zero angular rate: the true rate is 0, so the gyro reads its bias.
  gyro_bias_update(e.w_b_radps, Mat3<Scalar>::Identity() * (p_.zero_rate_sigma_radps * p_.zero_rate_sigma_radps));
}

template <class Scalar_>
void Pdr<Scalar_>::pseudo_velocity_update(PdrEpochResult<Scalar>* r) {
  EskfObservation<Scalar, 3> obs;
  const Scalar L = have_speed_ ? step_L_ : Scalar(0);
  const Scalar T = have_speed_ ? step_T_ : Scalar(1);
  if (pseudo_velocity_observation(f_.nominal, L, T, p_.pseudo_velocity_sigma_mps, &obs) != EskfStatus::Ok) return;
  const unsigned consider = walking_consider();
  if (have_speed_) {
    if (eskf_update(f_, obs, Scalar(0), consider).status != EskfStatus::Ok) return;
    if (r->step) {
      r->forward_update = true;
      r->step_length_m = L;
      ++counters_.forward_updates;
    }
  } else {
    EskfObservation<Scalar, 2> lv;
    lv.dz = obs.dz.template tail<2>();
    lv.H = obs.H.template bottomRows<2>();
    lv.R = obs.R.template bottomRightCorner<2, 2>();
    if (eskf_update(f_, lv, Scalar(0), consider).status != EskfStatus::Ok) return;
  }
  eskf_inject(f_);
}

template <class Scalar_>
void Pdr<Scalar_>::catch_up_pending_step(Scalar interval_s) {
  Scalar psi = Scalar(0);
  if (!device_heading(f_.nominal.ins.C_b_n, &psi)) return;
  const Vec3<Scalar> forward_n = C_n_h_from_heading(psi).transpose() * Vec3<Scalar>::UnitX();
  f_.nominal.ins.p_n_m += forward_n * (f_.nominal.s * pending_L_ / pending_T_ * interval_s);
  ++counters_.caught_up_steps;
}

template <class Scalar_>
void Pdr<Scalar_>::handle_gap(double dt_s) {
  using namespace eskf;
  ++counters_.gaps;
  counters_.gap_time_s += dt_s;
  const Scalar dt = Scalar(dt_s);
  steps_.reset();
  still_.reset();
  rest_bias_.reset();
  have_step_ = have_speed_ = false;
  prev_step_interval_s_ = Scalar(0);
  pending_T_ = Scalar(0);
  if (!aligned_) return;
  const Scalar dv = p_.gap_velocity_sigma_mps, dp = dt * p_.gap_velocity_sigma_mps, da = dt * p_.gap_rate_sigma_radps;
  for (int i = 0; i < 3; ++i) {
    f_.P(kPos + i, kPos + i) += dp * dp;
    f_.P(kVel + i, kVel + i) += dv * dv;
    f_.P(kAtt + i, kAtt + i) += da * da;
  }
}

using Pdrd = Pdr<double>;
using Pdrf = Pdr<float>;

// Compiled once in this project's own build (docs/architecture.md, "Build").
#ifdef MFM_EXTERN_TEMPLATES
extern template class Pdr<float>;
extern template class Pdr<double>;
#endif

}  // namespace mfm
