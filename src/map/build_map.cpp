#include "mfm/map/build_map.hpp"

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <utility>

namespace mfm::map {

namespace {

/// BiasMode::kOverlap (build_map.hpp): per recording the body-frame offset against the map of the
/// others, iterated, the mean over recordings held at zero; the samples' fields corrected in place.
void calibrate_by_overlap(std::vector<std::vector<io::FieldSample>>& per_rec,
                          const std::vector<std::vector<Eigen::Matrix3d>>& C, const BuildMapOptions& opt,
                          BuildMapReport* rep) {
  const std::size_t R = per_rec.size();
  RasterOptions ro = opt.raster;  // the paper's cell means with Eq. 6: the others' field
  for (int it = 0; it < opt.overlap_iterations; ++it) {
    std::vector<Eigen::Vector3d> delta(R, Eigen::Vector3d::Zero());
    std::vector<std::size_t> used(R, 0);
    for (std::size_t r = 0; r < R; ++r) {
      std::vector<io::FieldSample> others;
      for (std::size_t q = 0; q < R; ++q)
        if (q != r) others.insert(others.end(), per_rec[q].begin(), per_rec[q].end());
      const MagneticMap m = rasterize(others, ro);
      const GridMapView<double> view = m.view();
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (std::size_t i = 0; i < per_rec[r].size(); ++i) {
        Eigen::Vector3d F;
        if (view.lookup(per_rec[r][i].p_xy_m, &F) != MapLookupStatus::Ok) continue;
        sum += C[r][i].transpose() * (per_rec[r][i].B_n_uT - F);
        ++used[r];
      }
      if (used[r] > 0) delta[r] = sum / static_cast<double>(used[r]);
    }
    // The gauge: the mean change over the recordings that overlap is zero.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    int n = 0;
    for (std::size_t r = 0; r < R; ++r)
      if (used[r] > 0) {
        mean += delta[r];
        ++n;
      }
    if (n > 0) mean /= n;
    // Relaxed by (R - 1) / R: where every recording overlaps every other, the residual against the
    // others' map is R / (R - 1) times the recording's own error, so this step is exact there (and
    // two recordings do not swap their offsets for ever).
    const double relax = static_cast<double>(n - 1) / static_cast<double>(std::max(n, 1));
    for (std::size_t r = 0; r < R; ++r) {
      if (used[r] == 0) continue;
      const Eigen::Vector3d d = relax * (delta[r] - mean);
      rep->recordings[r].bias_b_uT += d;
      for (std::size_t i = 0; i < per_rec[r].size(); ++i) per_rec[r][i].B_n_uT -= C[r][i] * d;
    }
    for (std::size_t r = 0; r < R; ++r) rep->recordings[r].overlap_samples = used[r];
  }
  for (std::size_t r = 0; r < R; ++r) {
    RecordingReport& rr = rep->recordings[r];
    rr.bias_verdict = rr.overlap_samples == 0
                          ? "overlap: none with the other recordings (offset left at zero)"
                          : "overlap: " + std::to_string(rr.overlap_samples) + " of " + std::to_string(per_rec[r].size()) +
                                " samples on the others' map";
  }
}

}  // namespace

MagneticMap build_map(const std::vector<SurveyRecording>& recordings, const BuildMapOptions& opt,
                      BuildMapReport* report) {
  if (recordings.empty()) throw std::invalid_argument("build_map: no survey recordings");
  if (opt.field_model != kFieldModelCellMean && opt.field_model != kFieldModelGp)
    throw std::invalid_argument("build_map: unknown field model '" + opt.field_model + "'");
  if (opt.bias == BiasMode::kOverlap && recordings.size() < 2)
    throw std::invalid_argument("build_map: the overlap calibration needs two recordings or more");
  if (opt.overlap_iterations < 1) throw std::invalid_argument("build_map: overlap_iterations must be >= 1");
  BuildMapReport rep;
  std::vector<std::vector<io::FieldSample>> per_recording;
  std::vector<std::vector<Eigen::Matrix3d>> attitudes;  // with kOverlap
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
      } else if (opt.bias == BiasMode::kZero) {
        rr.bias_verdict = "zero (not calibrated)";
      }
      std::vector<Eigen::Matrix3d> C;
      io::FieldSamples fs = field_samples_from_poses(poses, rec.mag_uT, rr.bias_b_uT, opt.bias_options.max_pose_gap_s,
                                                     opt.bias == BiasMode::kOverlap ? &C : nullptr);
      if (fs.samples.empty()) throw std::runtime_error("no magnetometer sample within the survey poses' span");
      for (io::FieldSample& f : fs.samples) f.source = static_cast<int>(rep.recordings.size());
      rr.field_samples = fs.samples.size();
      rr.skipped_outside_span = fs.skipped_outside_span;
      rr.skipped_in_gap = fs.skipped_in_gap;
      per_recording.push_back(std::move(fs.samples));
      attitudes.push_back(std::move(C));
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
  if (opt.bias == BiasMode::kOverlap) calibrate_by_overlap(per_recording, attitudes, opt, &rep);
  std::vector<io::FieldSample> pooled;
  for (const auto& v : per_recording) pooled.insert(pooled.end(), v.begin(), v.end());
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
  prov["bias"] = opt.bias == BiasMode::kCalibrate ? "calibrate" : opt.bias == BiasMode::kOverlap ? "overlap" : "zero";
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
