#pragma once
/// @file mag_profile.hpp
/// The observed magnetic field profile of the matching (Eq. 17): PDR positions, PDR attitudes and
/// raw body-frame magnetometer samples over the last stretch of walking.
///
/// Resampling along distance: the raw samples (at the magnetometer's rate) are binned along the
/// cumulative horizontal distance walked, one profile point per `spacing_m` of walking (by default
/// one map cell, 0.3 m). A profile point holds
///   - the mean PDR position of the bin's samples,
///   - the mean raw body-frame field of the bin's samples (the averaging of the observed profile
///     mentioned after Eq. 21; body-frame samples are averaged as they are, so a constant
///     body-frame bias stays constant and is still removed by the differential profile),
///   - the PDR attitude of one sample, the one whose walked distance is nearest the bin's middle
///     (the earliest of equally near ones): an attitude is not averaged, and within one bin
///     (a fraction of a second of walking) it hardly changes,
///   - the time span of the bin, the time of that middle sample and the number of samples.
/// So the profile's points are equally spaced in walked distance, not in time: the spacing of the
/// profile is this resampling. Standing still adds samples to the open bin without advancing it.
/// If one sample advances the distance by more than one spacing (a jump of the PDR position), the
/// bins in between are empty and are not created (counted in MagProfileCounters); the points on
/// either side are then further apart than one spacing.
///
/// Positions are the PDR's own (relative) trajectory in the map plane: a jump of the position
/// (e.g. a matching fix applied to the PDR) counts as walking. Feed the uncorrected relative
/// trajectory, or reset() after applying a fix.
///
/// The window keeps the last ceil(length_m / spacing_m) complete points (at most PointCapacity);
/// older points are dropped. Samples with non-finite values, or with a time before the last
/// accepted one, are refused and counted, never stored.
///
/// Time: sample and point times are double seconds whatever the Scalar (a float time since boot
/// resolves only milliseconds).
///
/// Core header: fixed-size storage, no allocation, exceptions, I/O or threads.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "mfm/types.hpp"

namespace mfm {

template <class Scalar_>
struct MagProfileParams {
  using Scalar = Scalar_;
  Scalar length_m = Scalar(13);    ///< walked length of the profile window [m] (the paper's ~13 m)
  Scalar spacing_m = Scalar(0.3);  ///< walked distance per profile point [m] (one map cell)
  int min_points = 10;             ///< complete points needed before ready() (a caller's threshold)

  /// True if length and spacing are positive and finite and min_points is positive.
  bool is_valid() const {
    using std::isfinite;
    return spacing_m > Scalar(0) && isfinite(spacing_m) && length_m > Scalar(0) && isfinite(length_m) &&
           min_points > 0;
  }
  /// Number of points of a full window, ceil(length_m / spacing_m) (a ratio within 1e-4 of an
  /// integer is taken as that integer), at most `capacity`; 0 for invalid parameters.
  int window_points(int capacity) const {
    using std::ceil;
    if (!is_valid()) return 0;
    const Scalar ratio = length_m / spacing_m - Scalar(1e-4);
    if (!(ratio < Scalar(capacity))) return capacity;
    const int n = static_cast<int>(ceil(ratio));
    return n < 1 ? 1 : n;
  }
};

/// One point of the observed profile (one bin of walked distance).
template <class Scalar_>
struct MagProfilePoint {
  using Scalar = Scalar_;
  Vec2<Scalar> p_xy_m = Vec2<Scalar>::Zero();      ///< mean PDR position of the bin [m, x east, y north]
  Mat3<Scalar> C_b_n = Mat3<Scalar>::Identity();   ///< PDR attitude of the sample nearest the bin's middle
  Vec3<Scalar> m_b_uT = Vec3<Scalar>::Zero();      ///< mean raw body-frame field (bias not removed) [uT]
  double t_begin_s = 0.0;                          ///< time of the bin's first sample [s] (double)
  double t_end_s = 0.0;                            ///< time of the bin's last sample [s] (double)
  double t_mid_s = 0.0;                            ///< time of the sample whose attitude is kept [s] (double)
  int sample_count = 0;                            ///< raw samples averaged into the point
};

/// One accepted raw sample, as kept in the buffer's raw ring (for inspection).
template <class Scalar_>
struct MagProfileRawSample {
  using Scalar = Scalar_;
  double t_s = 0.0;  ///< [s], double whatever the Scalar
  Vec2<Scalar> p_xy_m = Vec2<Scalar>::Zero();
  Mat3<Scalar> C_b_n = Mat3<Scalar>::Identity();
  Vec3<Scalar> m_b_uT = Vec3<Scalar>::Zero();
  Scalar walked_m = Scalar(0);  ///< cumulative horizontal distance since reset() [m]
};

enum class MagProfilePushStatus {
  Ok,             ///< sample accepted
  NonFinite,      ///< a value was NaN or infinite: refused
  TimeWentBack,   ///< t_s before the last accepted sample's time: refused
  InvalidParams   ///< the buffer's parameters are not valid (MagProfileParams::is_valid): refused
};

struct MagProfileCounters {
  std::int64_t samples_accepted = 0;
  std::int64_t refused_non_finite = 0;
  std::int64_t refused_time = 0;
  std::int64_t refused_params = 0;
  std::int64_t points_completed = 0;   ///< complete points produced since reset()
  std::int64_t points_dropped = 0;     ///< complete points dropped from the window's old end
  std::int64_t empty_bins_skipped = 0; ///< bins jumped over by one sample (see the file comment)
};

/// Rolling observed profile. RawCapacity: how many of the latest accepted raw samples are kept for
/// inspection (raw(); the binning itself works online and needs none of them, 0 is allowed);
/// PointCapacity: the largest window in points (64 covers 13 m at 0.3 m).
template <class Scalar_, int RawCapacity = 128, int PointCapacity = 64>
class MagProfileBuffer {
 public:
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat3 = mfm::Mat3<Scalar>;
  using Point = MagProfilePoint<Scalar>;
  using RawSample = MagProfileRawSample<Scalar>;
  static_assert(PointCapacity > 0, "MagProfileBuffer needs room for at least one point");
  static_assert(RawCapacity >= 0, "RawCapacity must not be negative");
  static constexpr int kPointCapacity = PointCapacity;
  static constexpr int kRawCapacity = RawCapacity;

  explicit MagProfileBuffer(const MagProfileParams<Scalar>& params = MagProfileParams<Scalar>()) : params_(params) {
    reset();
  }

  /// New parameters; clears the buffer.
  void set_params(const MagProfileParams<Scalar>& params) {
    params_ = params;
    reset();
  }
  const MagProfileParams<Scalar>& params() const { return params_; }

  /// Forgets every sample and point (keeps the parameters); the counters restart.
  void reset() {
    window_points_ = params_.window_points(PointCapacity);
    head_ = 0;
    count_ = 0;
    raw_head_ = 0;
    raw_count_ = 0;
    have_last_ = false;
    last_t_s_ = 0.0;
    last_p_xy_m_ = Vec2::Zero();
    walked_m_ = Scalar(0);
    open_ = OpenBin{};
    counters_ = MagProfileCounters{};
  }

  /// Adds one magnetometer sample with the PDR position and attitude at its time: t_s [s] (double),
  /// p_xy_m [m, x east, y north] (PDR position in the map plane), C_b_n (PDR attitude, body to
  /// ENU; assumed a rotation), m_b_uT (raw magnetometer sample, body frame, bias not removed) [uT].
  MagProfilePushStatus push(double t_s, const Vec2& p_xy_m, const Mat3& C_b_n, const Vec3& m_b_uT) {
    using std::floor;
    using std::isfinite;
    if (window_points_ <= 0) {
      ++counters_.refused_params;
      return MagProfilePushStatus::InvalidParams;
    }
    if (!isfinite(t_s) || !p_xy_m.allFinite() || !C_b_n.allFinite() || !m_b_uT.allFinite()) {
      ++counters_.refused_non_finite;
      return MagProfilePushStatus::NonFinite;
    }
    if (have_last_ && t_s < last_t_s_) {
      ++counters_.refused_time;
      return MagProfilePushStatus::TimeWentBack;
    }

    const Scalar spacing = params_.spacing_m;
    if (have_last_) {
      const Scalar step = (p_xy_m - last_p_xy_m_).norm();
      walked_m_ += step;
      open_.distance_m += step;
      if (open_.distance_m >= spacing) {
        // The sample lies in a later bin: close the open one, skip any empty bins in between.
        Scalar bins = floor(open_.distance_m / spacing);
        if (bins < Scalar(1)) bins = Scalar(1);  // rounding of the division
        close_open_bin();
        const Scalar skipped = bins - Scalar(1);
        counters_.empty_bins_skipped += static_cast<std::int64_t>(skipped < Scalar(1e9) ? skipped : Scalar(1e9));
        Scalar d = open_.distance_m - bins * spacing;
        if (d < Scalar(0)) d = Scalar(0);
        if (d >= spacing) d = Scalar(0);  // rounding guard: stay inside the new bin
        open_ = OpenBin{};
        open_.distance_m = d;
      }
    }
    add_to_open_bin(t_s, p_xy_m, C_b_n, m_b_uT);
    store_raw(t_s, p_xy_m, C_b_n, m_b_uT);
    have_last_ = true;
    last_t_s_ = t_s;
    last_p_xy_m_ = p_xy_m;
    ++counters_.samples_accepted;
    return MagProfilePushStatus::Ok;
  }

  /// Number of complete points in the window.
  int point_count() const { return count_; }
  /// Complete point i of the window, 0 = oldest. Precondition: 0 <= i < point_count().
  const Point& point(int i) const { return points_[static_cast<std::size_t>((head_ + i) % PointCapacity)]; }
  /// Points of a full window: min(ceil(length_m / spacing_m), PointCapacity).
  int window_points() const { return window_points_; }
  /// Walked length covered by the complete points, point_count() * spacing_m [m] (empty bins
  /// skipped by a position jump are not included).
  Scalar window_length_m() const { return Scalar(count_) * params_.spacing_m; }
  /// True once the window holds window_points() points, i.e. covers length_m of walking (or, if
  /// PointCapacity is too small for that, once the ring is full).
  bool full() const { return window_points_ > 0 && count_ >= window_points_; }
  /// True once the window holds at least params().min_points points.
  bool ready() const { return count_ >= params_.min_points; }
  /// Horizontal distance walked since reset() [m].
  Scalar walked_length_m() const { return walked_m_; }
  /// Samples in the open (incomplete) bin, and its walked distance so far [m].
  int open_bin_samples() const { return open_.count; }
  Scalar open_bin_length_m() const { return open_.distance_m; }

  /// Accepted raw samples kept (the latest min(accepted, RawCapacity)) and sample i, 0 = oldest.
  int raw_count() const { return raw_count_; }
  const RawSample& raw(int i) const { return raw_[static_cast<std::size_t>(raw_index(i))]; }

  const MagProfileCounters& counters() const { return counters_; }

 private:
  /// Running sums of the open bin. Position and field are summed relative to the bin's first
  /// sample, which keeps float sums accurate far from the origin.
  struct OpenBin {
    int count = 0;
    Scalar distance_m = Scalar(0);  ///< walked distance from the bin's start to the latest sample
    Vec2 p_first = Vec2::Zero();
    Vec3 m_first = Vec3::Zero();
    Vec2 sum_dp = Vec2::Zero();
    Vec3 sum_dm = Vec3::Zero();
    double t_begin = 0.0, t_end = 0.0, t_mid = 0.0;
    Scalar mid_gap = Scalar(0);  ///< |distance - spacing / 2| of the kept attitude's sample
    Mat3 C_mid = Mat3::Identity();
  };

  void add_to_open_bin(double t_s, const Vec2& p, const Mat3& C, const Vec3& m) {
    using std::abs;
    OpenBin& o = open_;
    const Scalar gap = abs(o.distance_m - Scalar(0.5) * params_.spacing_m);
    if (o.count == 0) {
      o.p_first = p;
      o.m_first = m;
      o.t_begin = t_s;
      o.mid_gap = gap;
      o.C_mid = C;
      o.t_mid = t_s;
    } else {
      o.sum_dp += p - o.p_first;
      o.sum_dm += m - o.m_first;
      if (gap < o.mid_gap) {  // strictly nearer: the earliest of equally near samples stays
        o.mid_gap = gap;
        o.C_mid = C;
        o.t_mid = t_s;
      }
    }
    o.t_end = t_s;
    ++o.count;
  }

  void close_open_bin() {
    const OpenBin& o = open_;
    if (o.count == 0) return;
    Point pt;
    const Scalar inv_n = Scalar(1) / Scalar(o.count);
    pt.p_xy_m = o.p_first + o.sum_dp * inv_n;
    pt.m_b_uT = o.m_first + o.sum_dm * inv_n;
    pt.C_b_n = o.C_mid;
    pt.t_begin_s = o.t_begin;
    pt.t_end_s = o.t_end;
    pt.t_mid_s = o.t_mid;
    pt.sample_count = o.count;
    if (count_ == window_points_) {  // drop the oldest
      head_ = (head_ + 1) % PointCapacity;
      --count_;
      ++counters_.points_dropped;
    }
    points_[static_cast<std::size_t>((head_ + count_) % PointCapacity)] = pt;
    ++count_;
    ++counters_.points_completed;
  }

  void store_raw(double t_s, const Vec2& p, const Mat3& C, const Vec3& m) {
    if constexpr (RawCapacity > 0) {
      RawSample s;
      s.t_s = t_s;
      s.p_xy_m = p;
      s.C_b_n = C;
      s.m_b_uT = m;
      s.walked_m = walked_m_;
      if (raw_count_ == RawCapacity) {
        raw_head_ = (raw_head_ + 1) % RawCapacity;
        --raw_count_;
      }
      raw_[static_cast<std::size_t>((raw_head_ + raw_count_) % RawCapacity)] = s;
      ++raw_count_;
    } else {
      (void)t_s;
      (void)p;
      (void)C;
      (void)m;
    }
  }

  int raw_index(int i) const {
    if constexpr (RawCapacity > 0) {
      return (raw_head_ + i) % RawCapacity;
    } else {
      (void)i;
      return 0;
    }
  }

  static constexpr int kRawStorage = RawCapacity > 0 ? RawCapacity : 1;

  MagProfileParams<Scalar> params_;
  int window_points_ = 0;
  std::array<Point, PointCapacity> points_{};
  int head_ = 0;   ///< ring index of the oldest point
  int count_ = 0;  ///< complete points in the window
  std::array<RawSample, kRawStorage> raw_{};
  int raw_head_ = 0;
  int raw_count_ = 0;
  bool have_last_ = false;
  double last_t_s_ = 0.0;
  Vec2 last_p_xy_m_ = Vec2::Zero();
  Scalar walked_m_ = Scalar(0);
  OpenBin open_{};
  MagProfileCounters counters_{};
};

}  // namespace mfm
