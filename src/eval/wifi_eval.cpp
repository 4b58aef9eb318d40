#include "mfm/eval/wifi_eval.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "mfm/map/survey_poses.hpp"

namespace mfm::eval {

WifiFixErrors wifi_fix_errors(const io::Recording& rec, const map::MagneticMap& map, const map::WifiFixOptions& o) {
  if (rec.wifi.empty()) throw std::runtime_error("the recording has no Wi-Fi scans (wifi.csv)");
  if (map.meta.wifi.empty()) throw std::runtime_error("the map has no Wi-Fi fingerprints");
  const std::vector<io::PoseSample> poses =
      rec.truth.empty() ? map::survey_poses(rec, map::SurveyPoseOptions{}, "the recording") : rec.truth;
  const map::PoseInterpolator track(poses, 1e9);
  const double t_first = rec.landmarks.empty() ? poses.front().t_s : rec.landmarks.front().t_s;
  WifiFixErrors out;
  out.first_error_m = out.first_sigma_m = std::numeric_limits<double>::quiet_NaN();
  double first_dt = std::numeric_limits<double>::infinity();
  for (const map::WifiScan& s : map::wifi_scans(rec.wifi)) {
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    if (track.at(s.t_s, &p, &q) != map::PoseInterpolator::Status::kOk) continue;
    ++out.scans;
    const auto fix = map::wifi_fix(map.meta.wifi, s, o);
    if (!fix) {
      ++out.unfixed;
      continue;
    }
    const double e = (fix->p_n_m - p.head<2>()).norm();
    out.error_m.push_back(e);
    out.sigma_m.push_back(fix->sigma_m);
    out.distance_dB.push_back(fix->distance_dB);
    out.known_share.push_back(static_cast<double>(fix->readings) / fix->heard);
    out.offset_dB.push_back(fix->offset_dB);
    if (std::abs(s.t_s - t_first) < first_dt) {
      first_dt = std::abs(s.t_s - t_first);
      out.first_error_m = e;
      out.first_sigma_m = fix->sigma_m;
    }
  }
  return out;
}

}  // namespace mfm::eval
