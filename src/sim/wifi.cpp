#include "mfm/sim/wifi.hpp"

#include <cmath>

namespace mfm::sim {

std::vector<AccessPoint> default_access_points(const FloorPlan& floor, Rng& rng) {
  std::vector<Eigen::Vector2d> where;
  for (const Room& r : floor.rooms) {
    // By the outer wall, away from the door.
    const double y = r.north ? r.area.y1_m - 0.5 : r.area.y0_m + 0.5;
    where.emplace_back(r.area.centre().x() + rng.uniform(-3, 3), y);
  }
  for (double x = floor.corridor.x0_m + 7.5; x < floor.corridor.x1_m; x += 15.0)
    where.emplace_back(x + rng.uniform(-2, 2), floor.corridor.centre().y());
  std::vector<AccessPoint> aps;
  constexpr double kChannels[] = {2412, 2437, 2462, 5180, 5240};
  for (std::size_t i = 0; i < where.size(); ++i) {
    AccessPoint ap;
    ap.bssid = 0x5e0000000000ULL + i;  // a locally administered address per access point
    ap.p_n_m = Eigen::Vector3d(where[i].x(), where[i].y(), 2.7);
    ap.rss_at_1m_dBm = rng.uniform(-40, -30);
    ap.freq_MHz = kChannels[static_cast<std::size_t>(rng.uniform(0, 5)) % 5];
    for (int k = 0; k < 3; ++k) {
      const double wavelength = rng.uniform(4, 12), dir = rng.uniform(0, 2 * M_PI);
      ap.shadow_k[static_cast<std::size_t>(k)] = (2 * M_PI / wavelength) * Eigen::Vector2d(std::cos(dir), std::sin(dir));
      ap.shadow_phase[static_cast<std::size_t>(k)] = rng.uniform(0, 2 * M_PI);
    }
    aps.push_back(ap);
  }
  return aps;
}

double mean_rss_dBm(const AccessPoint& ap, const Eigen::Vector3d& p, const WifiParams& w) {
  const double d = std::max(1.0, (p - ap.p_n_m).norm());
  double shadow = 0;
  for (int k = 0; k < 3; ++k)
    shadow += std::sin(ap.shadow_k[static_cast<std::size_t>(k)].dot(p.head<2>()) + ap.shadow_phase[static_cast<std::size_t>(k)]);
  // Three unit sines have an RMS of sqrt(3/2).
  return ap.rss_at_1m_dBm - 10 * w.path_loss_exponent * std::log10(d) + w.shadowing_dB * shadow / std::sqrt(1.5);
}

}  // namespace mfm::sim
