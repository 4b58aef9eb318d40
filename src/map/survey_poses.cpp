#include "mfm/map/survey_poses.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "mfm/io/time_series.hpp"

namespace mfm::map {

namespace {

struct SourceName {
  PoseSource source;
  const char* name;
};
constexpr SourceName kSourceNames[] = {
    {PoseSource::kAuto, "auto"},
    {PoseSource::kReference, "reference"},
    {PoseSource::kTruth, "truth"},
    {PoseSource::kLandmarks, "landmarks"},
    {PoseSource::kFoot, "foot"},
};

double median_of(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

double max_of(const std::vector<double>& v) {
  double m = std::numeric_limits<double>::quiet_NaN();
  for (double x : v)
    if (std::isfinite(x) && !(x <= m)) m = x;
  return m;
}

void fill_sigmas(const std::vector<double>& sigma_m, const std::vector<double>& heading_sigma_rad, SurveyPoseReport* r) {
  r->sigma_median_m = median_of(sigma_m);
  r->sigma_max_m = max_of(sigma_m);
  r->heading_sigma_median_rad = median_of(heading_sigma_rad);
  r->heading_sigma_max_rad = max_of(heading_sigma_rad);
}

}  // namespace

PoseSource resolve_pose_source(const io::Recording& rec, PoseSource source, const std::string& recording_name) {
  if (source != PoseSource::kAuto) return source;
  if (!rec.foot_imu.empty() && rec.landmarks.size() >= 2) return PoseSource::kFoot;
  if (rec.landmarks.size() >= 2) return PoseSource::kLandmarks;
  if (!rec.reference_poses.empty()) return PoseSource::kReference;
  throw std::runtime_error(recording_name + ": no survey pose source: no foot IMU with 2 control points, " +
                           std::to_string(rec.landmarks.size()) +
                           " landmark(s) (landmarks.csv; 2 needed), no reference poses (reference_poses.csv)");
}

std::string pose_source_name(PoseSource source) {
  for (const SourceName& s : kSourceNames)
    if (s.source == source) return s.name;
  throw std::invalid_argument("pose source: unknown enum value");
}

std::vector<std::string> pose_source_names() {
  std::vector<std::string> names;
  for (const SourceName& s : kSourceNames) names.emplace_back(s.name);
  return names;
}

PoseSource parse_pose_source(const std::string& name) {
  std::string known;
  for (const SourceName& s : kSourceNames) {
    if (name == s.name) return s.source;
    known += known.empty() ? s.name : std::string(", ") + s.name;
  }
  throw std::invalid_argument("unknown pose source '" + name + "' (known: " + known + ")");
}

std::vector<io::PoseSample> survey_poses(const io::Recording& rec, const SurveyPoseOptions& options,
                                         const std::string& recording_name, SurveyPoseReport* report) {
  SurveyPoseReport r;
  r.source = resolve_pose_source(rec, options.source, recording_name);
  std::vector<io::PoseSample> poses;
  switch (r.source) {
    case PoseSource::kAuto:  // resolved above
      throw std::logic_error("survey_poses: unresolved pose source");
    case PoseSource::kReference:
      if (rec.reference_poses.empty())
        throw std::runtime_error(recording_name + ": no reference poses (reference_poses.csv) for --poses reference");
      poses = rec.reference_poses;
      break;
    case PoseSource::kTruth:
      if (rec.truth.empty())
        throw std::runtime_error(recording_name + ": no truth poses (truth.csv; a simulation check) for --poses truth");
      poses = rec.truth;
      break;
    case PoseSource::kLandmarks: {
      if (rec.landmarks.size() < 2)
        throw std::runtime_error(recording_name + ": " + std::to_string(rec.landmarks.size()) +
                                 " landmark(s) (landmarks.csv); --poses landmarks needs at least 2");
      SmoothedTrack t;
      try {
        t = smooth_recording(rec, options.landmarks, options.landmarks_pdr);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(recording_name + ": --poses landmarks: " + e.what());
      }
      r.control_points = t.landmarks.size();
      for (const LandmarkFit& l : t.landmarks)
        if (l.flagged) r.flagged.push_back({l.t_s, l.p_n_m, l.residual_m.norm()});
      r.residual_rms_m = t.rms_residual_m;
      std::vector<double> sig, hsig;
      for (const SmoothedEpoch& e : t.epochs) {
        sig.push_back(e.sigma_m);
        hsig.push_back(e.heading_sigma_rad);
      }
      fill_sigmas(sig, hsig, &r);
      poses = smoothed_poses(t);
      break;
    }
    case PoseSource::kFoot: {
      PposResult p;
      try {
        p = ppos_poses(rec, options.foot, recording_name);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(recording_name + ": --poses foot: " + e.what());
      }
      r.control_points = p.control_points.size();
      double ss = 0;
      for (std::size_t i = 0; i < p.control_points.size(); ++i) {
        ss += p.control_points[i].residual_m.squaredNorm();
        const PposControlPoint& c = p.control_points[i];
        if (c.flagged) r.flagged.push_back({c.t_s, c.p_n_m, c.residual_m.norm()});
      }
      if (!p.control_points.empty()) r.residual_rms_m = std::sqrt(ss / double(p.control_points.size()));
      fill_sigmas(p.sigma_m, p.heading_sigma_rad, &r);
      poses = std::move(p.poses);
      break;
    }
  }
  if (report) *report = std::move(r);
  return poses;
}

}  // namespace mfm::map
