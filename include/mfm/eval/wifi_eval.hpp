#pragma once
/// @file eval/wifi_eval.hpp
/// How well a map's Wi-Fi fingerprints place a walk's scans: every scan within the walk's
/// reference poses (truth, or the survey poses of its landmarks, map/survey_poses.hpp) is fixed
/// (map/wifi_fingerprints.hpp) and compared with the pose at its time.

#include <cstddef>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/map/wifi_fingerprints.hpp"

namespace mfm::eval {

struct WifiFixErrors {
  std::size_t scans = 0;     ///< scans inside the reference's span
  std::size_t unfixed = 0;   ///< of those, without a fix (too few access points in common)
  std::vector<double> error_m, sigma_m;  ///< per fix: |fix - reference| and the fix's sigma
  /// per fix: the nearest fingerprint's signal distance, the share of the scan's readings on
  /// access points the map knows, the RSS offset removed (map/wifi_fingerprints.hpp)
  std::vector<double> distance_dB, known_share, offset_dB;
  /// The scan nearest the first landmark (or the truth's start): its error and sigma (NaN if none).
  double first_error_m = 0, first_sigma_m = 0;
};

/// Throws std::runtime_error if the recording has no Wi-Fi scans, no reference poses, or the map
/// no fingerprints.
WifiFixErrors wifi_fix_errors(const io::Recording& rec, const map::MagneticMap& map,
                              const map::WifiFixOptions& options = {});

}  // namespace mfm::eval
