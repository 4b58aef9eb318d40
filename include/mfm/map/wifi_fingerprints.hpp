#pragma once
/// @file map/wifi_fingerprints.hpp
/// Wi-Fi fingerprints of a surveyed floor and the coarse start fix they give (issue 3/6: a start
/// with no position). Beyond the paper, which starts from a known position.
///
/// `mfm_map build` turns every Wi-Fi scan of a survey recording that falls inside its survey
/// poses into a fingerprint: the scan's readings (access point, RSS) at the interpolated
/// position. A scan heard later is located by weighted k nearest neighbours in signal space: the
/// distance between two scans is the RMS difference of their RSS over the access points either
/// heard, one not heard counting as `missing_dBm`; the fix is the inverse-distance weighted mean
/// of the k nearest fingerprints' positions, and its sigma the weighted RMS spread of those about
/// the fix, with a floor (docs/matching.md, "The Wi-Fi start").

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "mfm/io/recording.hpp"

namespace mfm::map {

class PoseInterpolator;

/// One fingerprint: the readings of one survey scan at its position.
struct WifiFingerprint {
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();  ///< x east, y north [m]
  /// (index into WifiFingerprintDb::access_points, RSS [dBm]), by increasing index.
  std::vector<std::pair<std::uint32_t, double>> rss_dBm;
};

/// The fingerprints of one floor.
struct WifiFingerprintDb {
  std::vector<std::uint64_t> access_points;  ///< BSSIDs, each once
  std::vector<WifiFingerprint> fingerprints;
  bool empty() const { return fingerprints.empty(); }
};

/// One scan: its time and (BSSID, RSS [dBm]) readings.
struct WifiScan {
  double t_s = 0;
  std::vector<std::pair<std::uint64_t, double>> readings;
};

/// A recording's Wi-Fi readings grouped into scans (readings of one scan share its time).
std::vector<WifiScan> wifi_scans(const std::vector<io::WifiReading>& readings);

/// Adds a fingerprint for every scan with at least `min_readings` readings whose time the survey
/// poses cover (not in a pose gap). Returns how many were added.
std::size_t add_fingerprints(const std::vector<WifiScan>& scans, const PoseInterpolator& poses,
                             WifiFingerprintDb* db, std::size_t min_readings = 3);

struct WifiFixOptions {
  int k = 4;                  ///< nearest fingerprints averaged
  double missing_dBm = -100;  ///< RSS of an access point that one of the two scans did not hear
  int min_common = 3;         ///< a fingerprint sharing fewer access points with the scan is not a neighbour
  /// Remove the mean RSS difference over the common access points before the distance (phones
  /// differ by a few dB: docs/matching.md).
  bool compensate_offset = true;
  double min_sigma_m = 4.0;   ///< floor of the fix's sigma (docs/matching.md: the fixes' error on the folds)
};

struct WifiFix {
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();
  double sigma_m = 0;          ///< max(min_sigma_m, weighted RMS spread of the neighbours)
  int neighbours = 0;          ///< fingerprints averaged
  double distance_dB = 0;      ///< signal distance of the nearest one
  int readings = 0;            ///< of the scan, on access points of the database
  int heard = 0;               ///< of the scan, all
  double offset_dB = 0;        ///< the phone's RSS offset removed (0 without compensate_offset)
};

/// The fix of one scan; nothing if no fingerprint shares min_common access points with it.
std::optional<WifiFix> wifi_fix(const WifiFingerprintDb& db, const WifiScan& scan, const WifiFixOptions& options = {});

}  // namespace mfm::map
