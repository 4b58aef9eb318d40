#pragma once
/// @file sim/wifi.hpp
/// Simulated Wi-Fi: access points on the floor and the scans a phone hears as it walks, for the
/// Wi-Fi start (docs/matching.md). Beyond the paper. A log-distance path loss with a smooth
/// shadowing of its own per access point (the walls, furniture), the phone's RSS offset, per-scan
/// noise, a detection floor, and Android's integer dBm.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/sim/floor.hpp"
#include "mfm/sim/rng.hpp"

namespace mfm::sim {

struct AccessPoint {
  std::uint64_t bssid = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  double rss_at_1m_dBm = -35;
  double freq_MHz = 2437;
  /// Shadowing: a sum of plane waves over the floor, wave vectors [rad/m] and phases [rad].
  std::array<Eigen::Vector2d, 3> shadow_k{};
  std::array<double, 3> shadow_phase{};
};

struct WifiParams {
  double path_loss_exponent = 3.0;
  double shadowing_dB = 6.0;       ///< RMS of the spatial shadowing (the default scenario's fixes: 2.9 m RMS; IPIN 4.2-8.6 m)
  double noise_dB = 2.0;           ///< per reading
  double floor_dBm = -95;          ///< weaker readings are not heard
  double scan_interval_s = 4.0;    ///< Android's throttled scans (the IPIN phones: ~4 s)
  double phone_offset_sigma_dB = 3.0;  ///< a phone's RSS offset, drawn per recording
};

/// One access point in every room (by its outer wall, ceiling height) and one every 15 m along the
/// corridor; positions jittered, transmit power and channel drawn.
std::vector<AccessPoint> default_access_points(const FloorPlan& floor, Rng& rng);

/// Mean RSS of `ap` at `p_n_m` (path loss and shadowing, no noise or phone offset) [dBm].
double mean_rss_dBm(const AccessPoint& ap, const Eigen::Vector3d& p_n_m, const WifiParams& params);

/// The scans of a phone at `p_n_m(t)` over [0, duration_s]: one every scan_interval_s from a
/// random phase, each reading mean + offset_dB + noise rounded to whole dBm, if above the floor.
template <class Position>
std::vector<io::WifiReading> simulate_scans(const std::vector<AccessPoint>& aps, const WifiParams& params,
                                            double duration_s, double offset_dB, Rng& rng, Position&& p_n_m) {
  std::vector<io::WifiReading> out;
  for (double t = rng.uniform(0, params.scan_interval_s); t <= duration_s; t += params.scan_interval_s) {
    const Eigen::Vector3d p = p_n_m(t);
    for (const AccessPoint& ap : aps) {
      const double rss = std::round(mean_rss_dBm(ap, p, params) + offset_dB + params.noise_dB * rng.normal());
      if (rss > params.floor_dBm) out.push_back({t, ap.bssid, ap.freq_MHz, rss});
    }
  }
  return out;
}

}  // namespace mfm::sim
