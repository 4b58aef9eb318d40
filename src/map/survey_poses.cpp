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

bool finite_pose(const io::PoseSample& p) {
  return std::isfinite(p.t_s) && p.p_n_m.allFinite() && p.q_b_n.coeffs().allFinite();
}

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

PoseInterpolator::PoseInterpolator(const std::vector<io::PoseSample>& poses, double max_gap_s)
    : poses_(poses), max_gap_s_(max_gap_s) {
  if (!(max_gap_s > 0) || !std::isfinite(max_gap_s))
    throw std::invalid_argument("pose interpolation: the largest pose gap must be positive and finite");
  if (poses.size() < 2) throw std::invalid_argument("pose interpolation: fewer than two poses");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!finite_pose(poses[i]))
      throw std::invalid_argument("pose interpolation: pose " + std::to_string(i) + " is not finite");
    if (i > 0 && !(poses[i].t_s > poses[i - 1].t_s))
      throw std::invalid_argument("pose interpolation: pose " + std::to_string(i) + ": time does not increase");
  }
}

PoseInterpolator::Status PoseInterpolator::at(double t_s, Eigen::Vector3d* p_n_m, Eigen::Quaterniond* q_b_n) const {
  if (!(t_s >= poses_.front().t_s && t_s <= poses_.back().t_s)) return Status::kOutsideSpan;
  // First pose later than t: the interval is [k - 1, k].
  const std::size_t k = std::min(io::first_after(poses_, t_s), poses_.size() - 1);
  const io::PoseSample& a = poses_[k - 1];
  const io::PoseSample& b = poses_[k];
  if (t_s == a.t_s || t_s == b.t_s) {
    const io::PoseSample& e = t_s == a.t_s ? a : b;
    *p_n_m = e.p_n_m;
    *q_b_n = e.q_b_n.normalized();
    return Status::kOk;
  }
  if (b.t_s - a.t_s > max_gap_s_) return Status::kInGap;
  const double w = (t_s - a.t_s) / (b.t_s - a.t_s);
  *p_n_m = (1 - w) * a.p_n_m + w * b.p_n_m;
  *q_b_n = a.q_b_n.normalized().slerp(w, b.q_b_n.normalized()).normalized();
  return Status::kOk;
}

}  // namespace mfm::map
