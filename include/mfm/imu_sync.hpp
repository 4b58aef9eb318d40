#pragma once
/// @file imu_sync.hpp
/// Pairs accelerometer and gyroscope streams of different rates into IMU epochs for the
/// mechanisation (Eq. 8). Phones deliver the two sensors separately, at their own rates (the IPIN
/// logs: 50 Hz and 100 Hz) and with jitter; SDKs push samples as they arrive, possibly one stream
/// ahead of the other.
///
/// Epochs are at the gyroscope's times (the attitude is the quantity that integrates fastest); the
/// specific force at an epoch is interpolated linearly between the two accelerometer samples that
/// bracket it. An epoch is emitted once an accelerometer sample at or after its time has arrived.
/// Not interpolated (dropped and counted): gyroscope samples before the first accelerometer
/// sample, and those whose accelerometer bracket is longer than `max_gap_s` (a gap in the
/// accelerometer stream). A gap in the gyroscope stream shows as a long time between two epochs;
/// the PDR (pdr.hpp) reports it rather than integrating across.
///
/// Time: sample and epoch times are double seconds whatever the Scalar (times counted from boot
/// reach 1e5 s, where a float resolves only ~8 ms); the interpolation weight is computed in double
/// and cast to Scalar.
///
/// Core header: fixed-capacity ring buffers, no allocation, exceptions, I/O or threads.

#include <array>
#include <cmath>

#include "mfm/types.hpp"

namespace mfm {

/// One IMU epoch: time [s] (double whatever the Scalar), angular rate w_b [rad/s] and specific
/// force f_b [m/s^2], body frame.
template <class Scalar>
struct ImuEpoch {
  double t_s = 0.0;
  Vec3<Scalar> w_b_radps = Vec3<Scalar>::Zero();
  Vec3<Scalar> f_b_mps2 = Vec3<Scalar>::Zero();
};

/// What became of a pushed sample.
enum class SamplePush {
  Accepted,
  NotFinite,      ///< a non-finite time or value: ignored
  NotIncreasing,  ///< time not after the stream's previous sample: ignored
  OutOfRange,     ///< a time or value beyond its physical limit (types.hpp sensor_limits): ignored
  Overflow        ///< accepted, but the oldest pending sample of that stream had to be dropped
};

/// Counters of the synchroniser.
struct ImuSyncCounters {
  long epochs = 0;               ///< epochs emitted
  long gyro_dropped = 0;         ///< gyroscope samples not emitted (before the first acc, acc gap, overflow)
  long acc_dropped = 0;          ///< accelerometer samples dropped by overflow
  long rejected = 0;             ///< samples ignored as NotFinite, NotIncreasing or OutOfRange
};

template <class Scalar_, int kCapacity = 64>
class ImuSynchronizer {
  static_assert(kCapacity >= 4, "the ring buffers need a few samples");

 public:
  using Scalar = Scalar_;
  explicit ImuSynchronizer(Scalar max_gap_s = Scalar(0.25)) : max_gap_s_(max_gap_s) {}

  Scalar max_gap_s() const { return max_gap_s_; }
  const ImuSyncCounters& counters() const { return counters_; }

  /// One sample at time t_s [s] (double seconds, e.g. since boot).
  SamplePush push_gyro(double t_s, const Vec3<Scalar>& w_b_radps) { return push(gyro_, t_s, w_b_radps, true); }
  SamplePush push_acc(double t_s, const Vec3<Scalar>& f_b_mps2) { return push(acc_, t_s, f_b_mps2, false); }

  /// The next epoch, if one is ready. Call until it returns false after each push.
  bool pop(ImuEpoch<Scalar>* out) {
    while (!gyro_.empty()) {
      const Sample& g = gyro_.front();
      // Drop accelerometer samples no longer needed: keep the last one at or before g.
      while (acc_.size() >= 2 && acc_.at(1).t <= g.t) acc_.pop_front();
      if (acc_.empty()) return false;
      const Sample& a0 = acc_.front();
      if (g.t < a0.t) {  // before the first accelerometer sample (or one lost to overflow)
        gyro_.pop_front();
        ++counters_.gyro_dropped;
        continue;
      }
      if (a0.t == g.t) {
        emit(g, a0.v, out);
        return true;
      }
      if (acc_.size() < 2) return false;  // wait for the sample after g
      const Sample& a1 = acc_.at(1);
      if (a1.t - a0.t > double(max_gap_s_)) {  // accelerometer gap: do not interpolate across it
        gyro_.pop_front();
        ++counters_.gyro_dropped;
        continue;
      }
      const Scalar u = Scalar((g.t - a0.t) / (a1.t - a0.t));
      emit(g, Vec3<Scalar>(a0.v + (a1.v - a0.v) * u), out);
      return true;
    }
    return false;
  }

 private:
  struct Sample {
    double t = 0.0;
    Vec3<Scalar> v = Vec3<Scalar>::Zero();
  };
  struct Ring {
    std::array<Sample, kCapacity> data{};
    int head = 0, count = 0;
    bool have_last = false;
    double last_t = 0.0;
    bool empty() const { return count == 0; }
    int size() const { return count; }
    const Sample& front() const { return data[head]; }
    const Sample& at(int i) const { return data[(head + i) % kCapacity]; }
    void pop_front() {
      head = (head + 1) % kCapacity;
      --count;
    }
    bool push_back(const Sample& s) {  // false if the oldest was dropped
      bool dropped = false;
      if (count == kCapacity) {
        pop_front();
        dropped = true;
      }
      data[(head + count) % kCapacity] = s;
      ++count;
      return !dropped;
    }
  };

  SamplePush push(Ring& r, double t_s, const Vec3<Scalar>& v, bool is_gyro) {
    using std::isfinite;
    if (!isfinite(t_s) || !v.allFinite()) {
      ++counters_.rejected;
      return SamplePush::NotFinite;
    }
    const double limit = is_gyro ? sensor_limits::kAngularRate_radps : sensor_limits::kAcceleration_mps2;
    if (!(std::abs(t_s) <= sensor_limits::kTime_s) || !(double(v.cwiseAbs().maxCoeff()) <= limit)) {
      ++counters_.rejected;
      return SamplePush::OutOfRange;
    }
    if (r.have_last && !(t_s > r.last_t)) {
      ++counters_.rejected;
      return SamplePush::NotIncreasing;
    }
    r.have_last = true;
    r.last_t = t_s;
    Sample s;
    s.t = t_s;
    s.v = v;
    if (r.push_back(s)) return SamplePush::Accepted;
    ++(is_gyro ? counters_.gyro_dropped : counters_.acc_dropped);
    return SamplePush::Overflow;
  }

  void emit(const Sample& g, const Vec3<Scalar>& f, ImuEpoch<Scalar>* out) {
    out->t_s = g.t;
    out->w_b_radps = g.v;
    out->f_b_mps2 = f;
    gyro_.pop_front();
    ++counters_.epochs;
  }

  Scalar max_gap_s_;
  Ring gyro_, acc_;
  ImuSyncCounters counters_;
};

}  // namespace mfm
