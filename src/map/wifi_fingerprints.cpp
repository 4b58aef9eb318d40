#include "mfm/map/wifi_fingerprints.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "mfm/map/pose_interpolator.hpp"

namespace mfm::map {

std::vector<WifiScan> wifi_scans(const std::vector<io::WifiReading>& readings) {
  std::vector<WifiScan> scans;
  for (const io::WifiReading& r : readings) {
    if (scans.empty() || scans.back().t_s != r.t_s) scans.push_back({r.t_s, {}});
    scans.back().readings.emplace_back(r.bssid, r.rss_dBm);
  }
  return scans;
}

std::size_t add_fingerprints(const std::vector<WifiScan>& scans, const PoseInterpolator& poses, WifiFingerprintDb* db,
                             std::size_t min_readings) {
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  for (std::size_t i = 0; i < db->access_points.size(); ++i) index[db->access_points[i]] = static_cast<std::uint32_t>(i);
  std::size_t added = 0;
  for (const WifiScan& s : scans) {
    if (s.readings.size() < min_readings) continue;
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    if (poses.at(s.t_s, &p, &q) != PoseInterpolator::Status::kOk) continue;
    WifiFingerprint f;
    f.p_n_m = p.head<2>();
    for (const auto& [bssid, rss] : s.readings) {
      const auto [it, fresh] = index.emplace(bssid, static_cast<std::uint32_t>(db->access_points.size()));
      if (fresh) db->access_points.push_back(bssid);
      f.rss_dBm.emplace_back(it->second, rss);
    }
    std::sort(f.rss_dBm.begin(), f.rss_dBm.end());
    db->fingerprints.push_back(std::move(f));
    ++added;
  }
  return added;
}

namespace {

using Readings = std::vector<std::pair<std::uint32_t, double>>;

// Signal distance of a scan (its RSS less `offset_dB`) to a fingerprint: RMS over the union of
// the access points either heard, one not heard reading missing_dBm; `common` counts those both
// heard and `diff_sum` sums their (scan - offset - fingerprint) differences.
double signal_distance(const Readings& q, const Readings& f, double offset_dB, double missing_dBm, int* common,
                       double* diff_sum) {
  double sum = 0;
  int n = 0;
  *common = 0;
  *diff_sum = 0;
  std::size_t a = 0, b = 0;
  while (a < q.size() || b < f.size()) {
    double x, y;
    if (b == f.size() || (a < q.size() && q[a].first < f[b].first)) {
      x = q[a++].second - offset_dB;
      y = missing_dBm;
    } else if (a == q.size() || f[b].first < q[a].first) {
      x = missing_dBm;
      y = f[b++].second;
    } else {
      x = q[a++].second - offset_dB;
      y = f[b++].second;
      ++*common;
      *diff_sum += x - y;
    }
    sum += (x - y) * (x - y);
    ++n;
  }
  return std::sqrt(sum / n);
}

struct Neighbour {
  double d;
  std::size_t i;
  int common;
  double diff_sum;
};

// The k nearest fingerprints sharing min_common access points, nearest first.
std::vector<Neighbour> nearest(const WifiFingerprintDb& db, const Readings& q, double offset_dB, const WifiFixOptions& o) {
  std::vector<Neighbour> nb;
  for (std::size_t i = 0; i < db.fingerprints.size(); ++i) {
    Neighbour n{0, i, 0, 0};
    n.d = signal_distance(q, db.fingerprints[i].rss_dBm, offset_dB, o.missing_dBm, &n.common, &n.diff_sum);
    if (n.common >= o.min_common) nb.push_back(n);
  }
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, o.k)), nb.size());
  std::partial_sort(nb.begin(), nb.begin() + static_cast<std::ptrdiff_t>(k), nb.end(),
                    [](const Neighbour& x, const Neighbour& y) { return x.d < y.d || (x.d == y.d && x.i < y.i); });
  nb.resize(k);
  return nb;
}

}  // namespace

std::optional<WifiFix> wifi_fix(const WifiFingerprintDb& db, const WifiScan& scan, const WifiFixOptions& o) {
  // The scan in the database's indices; access points the survey never heard carry no position.
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  for (std::size_t i = 0; i < db.access_points.size(); ++i) index[db.access_points[i]] = static_cast<std::uint32_t>(i);
  Readings q;
  for (const auto& [bssid, rss] : scan.readings)
    if (const auto it = index.find(bssid); it != index.end()) q.emplace_back(it->second, rss);
  std::sort(q.begin(), q.end());
  if (static_cast<int>(q.size()) < o.min_common) return std::nullopt;

  std::vector<Neighbour> nb = nearest(db, q, 0, o);
  if (nb.empty()) return std::nullopt;
  double offset_dB = 0;
  if (o.compensate_offset) {
    // The phone's RSS offset against the survey's: the mean difference over the common access
    // points of the first neighbours; then the neighbours again without it.
    double sum = 0;
    int n = 0;
    for (const Neighbour& x : nb) {
      sum += x.diff_sum;
      n += x.common;
    }
    offset_dB = sum / n;
    nb = nearest(db, q, offset_dB, o);
  }
  const std::size_t k = nb.size();
  WifiFix fix;
  double wsum = 0;
  for (std::size_t j = 0; j < k; ++j) {
    const double w = 1.0 / (nb[j].d + 1e-3);
    fix.p_n_m += w * db.fingerprints[nb[j].i].p_n_m;
    wsum += w;
  }
  fix.p_n_m /= wsum;
  double spread2 = 0;
  for (std::size_t j = 0; j < k; ++j)
    spread2 += (1.0 / (nb[j].d + 1e-3)) * (db.fingerprints[nb[j].i].p_n_m - fix.p_n_m).squaredNorm();
  fix.sigma_m = std::max(o.min_sigma_m, std::sqrt(spread2 / wsum));
  fix.neighbours = static_cast<int>(k);
  fix.distance_dB = nb[0].d;
  fix.readings = static_cast<int>(q.size());
  fix.heard = static_cast<int>(scan.readings.size());
  fix.offset_dB = offset_dB;
  return fix;
}

}  // namespace mfm::map
