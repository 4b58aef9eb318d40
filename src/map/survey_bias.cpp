#include "mfm/map/survey_bias.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "mfm/map/survey_poses.hpp"

namespace mfm::map {

RecordingBias calibrate_recording_bias(const std::vector<io::PoseSample>& poses,
                                       const std::vector<io::Vec3Sample>& mag_b_uT,
                                       const RecordingBiasOptions& options) {
  const PoseInterpolator track(poses, options.max_pose_gap_s);
  MagCalibrationAccumulator<double> acc;
  RecordingBias out;
  for (std::size_t i = 0; i < mag_b_uT.size(); ++i) {
    const io::Vec3Sample& m = mag_b_uT[i];
    if (!std::isfinite(m.t_s) || !m.v.allFinite())
      throw std::invalid_argument("magnetometer bias: magnetometer sample " + std::to_string(i) + " is not finite");
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    if (track.at(m.t_s, &p, &q) != PoseInterpolator::Status::kOk) {
      ++out.skipped;
      continue;
    }
    acc.add(q.toRotationMatrix(), m.v);
  }
  if (acc.count == 0) throw std::invalid_argument("magnetometer bias: no magnetometer sample within the poses' span");
  out.calibration = calibrate_mag_bias(acc, options.calibration);
  return out;
}

std::string describe_bias_verdict(const MagCalibrationResult<double>& c, const MagCalibrationOptions<double>& opt) {
  char buf[320];
  if (c.observable) {
    std::snprintf(buf, sizeof buf, "observable (conditioning %.3g, error gain %.3g, residual %.3g uT%s)", c.conditioning,
                  c.error_gain, c.residual_rms_uT, c.converged ? "" : ", NOT CONVERGED");
  } else {
    std::snprintf(buf, sizeof buf,
                  "NOT OBSERVABLE (conditioning %.3g < %.3g; the bias along body direction (%.2f, %.2f, %.2f) trades "
                  "off against the field along n direction (%.2f, %.2f, %.2f))",
                  c.conditioning, opt.min_conditioning, c.weak_bias_b.x(), c.weak_bias_b.y(), c.weak_bias_b.z(),
                  c.weak_field_n.x(), c.weak_field_n.y(), c.weak_field_n.z());
  }
  return buf;
}

}  // namespace mfm::map
