#include "mfm/map/build_map.hpp"

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <utility>

namespace mfm::map {

MagneticMap build_map(const std::vector<SurveyRecording>& recordings, const BuildMapOptions& opt,
                      BuildMapReport* report) {
  if (recordings.empty()) throw std::invalid_argument("build_map: no survey recordings");
  if (opt.field_model != kFieldModelCellMean && opt.field_model != kFieldModelGp)
    throw std::invalid_argument("build_map: unknown field model '" + opt.field_model + "'");
  BuildMapReport rep;
  std::vector<io::FieldSample> pooled;
  WifiFingerprintDb wifi;
  for (const SurveyRecording& sr : recordings) {
    const io::Recording& rec = sr.recording;
    if (rec.meta.origin != recordings.front().recording.meta.origin)
      throw std::runtime_error(sr.name + ": geodetic origin differs from " + recordings.front().name +
                               "'s (the recordings are in different local frames)");
    RecordingReport rr;
    rr.name = sr.name;
    rr.mag_samples = rec.mag_uT.size();
    const std::vector<io::PoseSample> poses = survey_poses(rec, opt.poses, sr.name, &rr.pose_report);
    rr.poses = poses.size();
    if (poses.size() >= 2) rep.survey_duration_s += poses.back().t_s - poses.front().t_s;
    try {
      if (opt.bias == BiasMode::kCalibrate) {
        const RecordingBias b = calibrate_recording_bias(poses, rec.mag_uT, opt.bias_options);
        rr.calibration = b.calibration;
        rr.bias_verdict = describe_bias_verdict(b.calibration, opt.bias_options.calibration);
        if (opt.require_observable_bias && !b.calibration.observable)
          throw std::runtime_error("magnetometer bias " + rr.bias_verdict +
                                   "; a known vertical field component makes it observable, or take the bias as zero");
        rr.bias_b_uT = b.calibration.bias_b_uT;
      } else {
        rr.bias_verdict = "zero (not calibrated)";
      }
      io::FieldSamples fs = field_samples_from_poses(poses, rec.mag_uT, rr.bias_b_uT, opt.bias_options.max_pose_gap_s);
      if (fs.samples.empty()) throw std::runtime_error("no magnetometer sample within the survey poses' span");
      for (io::FieldSample& f : fs.samples) f.source = static_cast<int>(rep.recordings.size());
      rr.field_samples = fs.samples.size();
      rr.skipped_outside_span = fs.skipped_outside_span;
      rr.skipped_in_gap = fs.skipped_in_gap;
      pooled.insert(pooled.end(), fs.samples.begin(), fs.samples.end());
      if (opt.wifi_fingerprints && !rec.wifi.empty()) {
        const std::vector<WifiScan> scans = wifi_scans(rec.wifi);
        rr.wifi_scans = scans.size();
        rr.wifi_fingerprints =
            add_fingerprints(scans, PoseInterpolator(poses, opt.bias_options.max_pose_gap_s), &wifi);
      }
    } catch (const std::exception& e) {
      throw std::runtime_error(sr.name + " (" + pose_source_name(rr.pose_report.source) + " poses): " + e.what());
    }
    rep.recordings.push_back(rr);
  }
  rep.field_samples = pooled.size();

  MagneticMap map = rasterize(pooled, opt.raster, &rep.cells);
  if (opt.field_model == kFieldModelGp) rep.gp = fit_field_gp(pooled, map, opt.gp);
  rep.wifi_fingerprints = wifi.fingerprints.size();
  rep.wifi_access_points = wifi.access_points.size();
  map.meta.wifi = std::move(wifi);
  map.meta.origin = recordings.front().recording.meta.origin;
  for (const SurveyRecording& sr : recordings)
    if (!sr.recording.meta.building.empty()) {
      map.meta.building = sr.recording.meta.building;
      break;
    }
  nlohmann::json names = nlohmann::json::array();
  for (const RecordingReport& rr : rep.recordings) {
    map.meta.biases.push_back({rr.name, rr.bias_b_uT});
    names.push_back(rr.name);
  }
  nlohmann::json prov;
  prov["tool"] = opt.tool;
  prov["recordings"] = names;
  nlohmann::json sources = nlohmann::json::array();
  for (const RecordingReport& rr : rep.recordings) sources.push_back(pose_source_name(rr.pose_report.source));
  prov["poses"] = pose_source_name(opt.poses.source);
  prov["pose_sources"] = sources;  // per recording, kAuto resolved
  prov["bias"] = opt.bias == BiasMode::kCalibrate ? "calibrate" : "zero";
  if (opt.bias == BiasMode::kCalibrate) {
    const MagReference ref = opt.bias_options.calibration.reference;
    prov["bias_reference"] = ref == MagReference::kNone ? "none" : ref == MagReference::kVertical ? "vertical" : "full";
    if (ref == MagReference::kVertical) prov["bias_reference_vertical_uT"] = opt.bias_options.calibration.vertical_n_uT;
  }
  prov["max_pose_gap_s"] = opt.bias_options.max_pose_gap_s;
  if (rep.gp) {
    nlohmann::json hyper = nlohmann::json::array();
    for (const FieldGpHyper& h : rep.gp->hyper)
      hyper.push_back({{"lengthscale_m", h.lengthscale_m}, {"sigma_f_uT", h.sigma_f_uT}, {"sigma_n_uT", h.sigma_n_uT},
                       {"bin_m", h.bin_m}, {"cv_rms_uT", h.cv_rms_uT}});
    prov["field_gp"] = {{"hyper_enu", hyper}};
  }
  prov["field_samples"] = rep.field_samples;
  prov["wifi_fingerprints"] = rep.wifi_fingerprints;
  map.meta.provenance_json = prov.dump();

  const GridGeometry<double>& g = map.geometry();
  rep.width_m = g.cell_m * g.nx;
  rep.depth_m = g.cell_m * g.ny;
  rep.cell_area_m2 = g.cell_m * g.cell_m;
  if (report) *report = std::move(rep);
  return map;
}

}  // namespace mfm::map
