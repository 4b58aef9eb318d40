#pragma once
/// @file sim/rng.hpp
/// A small deterministic random number generator for the simulator: the same seed gives the same
/// numbers on every platform and standard library (std::normal_distribution does not promise that).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace mfm::sim {

/// xoshiro256** seeded through splitmix64, with uniform and Gaussian draws of its own.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (auto& w : s_) {
      seed += 0x9E3779B97F4A7C15ull;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      w = z ^ (z >> 31);
    }
  }

  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal (Box-Muller; one of the pair is kept for the next call).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(6.283185307179586 * u2);
    has_spare_ = true;
    return r * std::cos(6.283185307179586 * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  /// A vector of three independent normal draws times sigma. The draws are sequenced explicitly
  /// (z, then y, then x: the order GCC gave the former constructor-argument form), because the
  /// evaluation order of function arguments is unspecified and would differ between compilers.
  Eigen::Vector3d normal3(double sigma = 1.0) {
    const double z = normal(), y = normal(), x = normal();
    return sigma * Eigen::Vector3d(x, y, z);
  }
  /// A child generator drawn from this one (advances this generator).
  Rng fork(std::uint64_t stream) { return Rng(next() ^ (stream * 0xD1B54A32D192ED03ull)); }
  /// Generator number `id` of a seed, independent of any other draw: what one recording of a
  /// scenario gets, so that leaving another recording out changes nothing in it.
  static Rng stream(std::uint64_t seed, std::uint64_t id) { return Rng(seed * 0x9E3779B97F4A7C15ull + id * 0xD1B54A32D192ED03ull + 1); }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4]{};
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace mfm::sim
