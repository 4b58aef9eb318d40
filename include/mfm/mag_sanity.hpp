#pragma once
/// @file mag_sanity.hpp
/// Plausibility of the magnetometer stream, so that a sensor that cannot be matched (dead, stuck,
/// in the wrong units) turns the matching off instead of giving confident wrong fixes (the
/// Locator's PDR then carries on alone). Not in the paper.
///
/// The stream is judged in blocks of `block_s` of magnetometer time. A block is bad when
///   - the median field magnitude lies outside [min_magnitude_uT, max_magnitude_uT]: a dead
///     sensor (zeros), or one in other units (Gauss, mG) read as uT; the Earth's field is 25-65 uT,
///     indoor anomalies and a phone's hard iron add at most a few hundred;
///   - every component stays within `stuck_range_uT` while the gyro turned the phone by at least
///     `stuck_rotation_rad`: a stuck (frozen or saturated) sensor, since a working one sees the
///     Earth's field turn with the phone.
/// One bad block makes the verdict bad at once, and so do `min_block_samples` successive samples
/// whose magnitude is out of range (without waiting for the block's end); `recover_blocks` good
/// blocks in a row make it good again. A block with too few samples leaves the verdict as it is.
///
/// Core header: fixed-size storage, no allocation, exceptions or I/O.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "mfm/types.hpp"

namespace mfm {

/// What the magnetometer looks like.
enum class MagVerdict : std::uint8_t {
  Unknown,    ///< not enough data yet
  Plausible,  ///< a working sensor
  Magnitude,  ///< the field magnitude is not the Earth's (dead, or other units)
  Stuck       ///< the reading does not move while the phone turns
};

/// "unknown", "plausible", "magnitude", "stuck".
inline const char* mag_verdict_name(MagVerdict v) {
  switch (v) {
    case MagVerdict::Unknown: return "unknown";
    case MagVerdict::Plausible: return "plausible";
    case MagVerdict::Magnitude: return "magnitude";
    case MagVerdict::Stuck: return "stuck";
  }
  return "?";
}

inline bool mag_verdict_bad(MagVerdict v) { return v == MagVerdict::Magnitude || v == MagVerdict::Stuck; }

template <class Scalar_>
struct MagSanityParams {
  using Scalar = Scalar_;
  double block_s = 2.0;                        ///< length of a judged block [s]
  int min_block_samples = 5;                   ///< fewer samples: the block is not judged
  Scalar min_magnitude_uT = Scalar(5);
  Scalar max_magnitude_uT = Scalar(400);
  Scalar stuck_range_uT = Scalar(0.02);        ///< largest per-component spread of a stuck sensor
  Scalar stuck_rotation_rad = Scalar(0.35);    ///< the phone turned at least this (20 deg) in the block
  int recover_blocks = 2;                      ///< good blocks in a row that clear a bad verdict

  bool is_valid() const {
    using std::isfinite;
    return block_s > 0 && isfinite(block_s) && min_block_samples >= 1 && min_magnitude_uT >= 0 &&
           max_magnitude_uT > min_magnitude_uT && isfinite(max_magnitude_uT) && stuck_range_uT >= 0 &&
           stuck_rotation_rad > 0 && recover_blocks >= 1;
  }
};

template <class Scalar_>
class MagSanity {
 public:
  using Scalar = Scalar_;
  using Vec3 = mfm::Vec3<Scalar>;
  /// Samples of a block whose magnitudes are kept for the median (more are counted, not kept).
  static constexpr int kMaxBlockSamples = 512;

  explicit MagSanity(const MagSanityParams<Scalar>& params = {}) : p_(params) {}

  /// A magnetometer sample (time order; non-finite values count as bad magnitudes).
  void push_mag(double t_s, const Vec3& m_b_uT) {
    if (!open_) open_block(t_s);
    else if (t_s >= block_t0_ + p_.block_s) {
      close_block();
      open_block(t_s);
    }
    using std::isfinite;
    const Scalar mag = m_b_uT.norm();
    if (mag >= p_.min_magnitude_uT && mag <= p_.max_magnitude_uT) {
      bad_run_ = 0;
    } else if (++bad_run_ >= p_.min_block_samples && !bad()) {
      mark_bad(MagVerdict::Magnitude, t_s);
    }
    if (n_ < kMaxBlockSamples) magnitudes_[static_cast<std::size_t>(n_)] = isfinite(mag) ? mag : Scalar(-1);
    ++n_;
    if (n_ == 1) {
      lo_ = hi_ = m_b_uT;
    } else {
      lo_ = lo_.cwiseMin(m_b_uT);
      hi_ = hi_.cwiseMax(m_b_uT);
    }
  }

  /// The phone's rotation since the previous call [rad] (|w| dt of a gyro epoch).
  void push_rotation(Scalar angle_rad) {
    using std::isfinite;
    if (open_ && isfinite(angle_rad)) rotation_rad_ += angle_rad;
  }

  MagVerdict verdict() const { return verdict_; }
  bool bad() const { return mag_verdict_bad(verdict_); }
  /// Blocks judged bad so far, and the time the current bad verdict began (NaN if good).
  long bad_blocks() const { return bad_blocks_; }
  double bad_since_s() const { return bad_since_s_; }
  /// The first bad verdict of the stream and its time (Unknown / NaN if none).
  MagVerdict first_bad() const { return first_bad_; }
  double first_bad_s() const { return first_bad_s_; }
  /// The median magnitude of the latest judged block [uT] (NaN before).
  Scalar last_median_uT() const { return last_median_uT_; }

 private:
  void open_block(double t_s) {
    open_ = true;
    block_t0_ = t_s;
    n_ = 0;
    rotation_rad_ = Scalar(0);
  }

  void close_block() {
    if (n_ < p_.min_block_samples) return;
    const int k = std::min(n_, kMaxBlockSamples);
    auto* b = magnitudes_.data();
    std::nth_element(b, b + k / 2, b + k);
    const Scalar median = b[k / 2];
    last_median_uT_ = median;
    MagVerdict v = MagVerdict::Plausible;
    if (!(median >= p_.min_magnitude_uT && median <= p_.max_magnitude_uT)) v = MagVerdict::Magnitude;
    else if ((hi_ - lo_).maxCoeff() <= p_.stuck_range_uT && rotation_rad_ >= p_.stuck_rotation_rad)
      v = MagVerdict::Stuck;
    if (mag_verdict_bad(v)) {
      ++bad_blocks_;
      if (!bad()) mark_bad(v, block_t0_);
      good_run_ = 0;
    } else if (bad()) {
      if (++good_run_ >= p_.recover_blocks) {
        verdict_ = MagVerdict::Plausible;
        bad_since_s_ = kNaN;
        good_run_ = 0;
      }
    } else {
      verdict_ = MagVerdict::Plausible;
    }
  }

  void mark_bad(MagVerdict v, double t_s) {
    bad_since_s_ = t_s;
    if (first_bad_ == MagVerdict::Unknown) {
      first_bad_ = v;
      first_bad_s_ = t_s;
    }
    verdict_ = v;
    good_run_ = 0;
  }

  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  MagSanityParams<Scalar> p_;
  std::array<Scalar, kMaxBlockSamples> magnitudes_{};
  bool open_ = false;
  double block_t0_ = 0;
  int n_ = 0;
  Vec3 lo_ = Vec3::Zero(), hi_ = Vec3::Zero();
  Scalar rotation_rad_ = Scalar(0);
  MagVerdict verdict_ = MagVerdict::Unknown;
  int good_run_ = 0;
  int bad_run_ = 0;  ///< successive samples of an out-of-range magnitude
  long bad_blocks_ = 0;
  double bad_since_s_ = kNaN;
  MagVerdict first_bad_ = MagVerdict::Unknown;
  double first_bad_s_ = kNaN;
  Scalar last_median_uT_ = std::numeric_limits<Scalar>::quiet_NaN();
};

}  // namespace mfm
