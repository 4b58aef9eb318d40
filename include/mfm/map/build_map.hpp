#pragma once
/// @file map/build_map.hpp
/// Map generation from survey recordings (paper Section IV): survey poses (survey_poses.hpp) ->
/// magnetometer bias per recording (Eqs. 1-5, survey_bias.hpp) -> field samples in n (Eq. 5) of all
/// recordings pooled -> per-cell means (Eq. 7) -> empty cells by Eq. 6 (rasterize.hpp).

#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/map/field_gp.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/map/rasterize.hpp"
#include "mfm/map/survey_bias.hpp"
#include "mfm/map/survey_poses.hpp"

namespace mfm::map {

/// What is subtracted from each recording's magnetometer.
enum class BiasMode {
  kZero,       ///< nothing: the stream is taken as calibrated (e.g. by the phone's OS)
  kCalibrate,  ///< Eqs. 1-5 over the recording's own survey poses
  /// Across the survey (needs two recordings or more): each recording's offset in its body frame
  /// against the map of the other recordings where they overlap, b_r = mean_i C_b_n,i^T (B_n,i -
  /// F_others(p_i)), each step relaxed by (R - 1) / R (exact where all R overlap everywhere),
  /// iterated `overlap_iterations` times from zero, the mean over the recordings
  /// held at zero (the survey's level is the recordings' average; the streams taken as calibrated
  /// on average, as kZero). For phones whose OS calibrations leave different offsets (Table I).
  kOverlap,
};

struct BuildMapOptions {
  RasterOptions raster;
  /// How the cells get their values: kFieldModelCellMean (Eq. 7 per-cell means, Eq. 6 for empty
  /// cells within raster.interpolation_radius_m: the paper's) or kFieldModelGp (the same cells,
  /// valued by the Gaussian process of field_gp.hpp, with a predictive standard deviation).
  std::string field_model = kFieldModelCellMean;
  FieldGpOptions gp;
  SurveyPoseOptions poses;
  BiasMode bias = BiasMode::kCalibrate;
  /// Calibration options and the largest pose gap (also used for the field samples, whatever `bias`).
  RecordingBiasOptions bias_options;
  /// With kCalibrate: a recording whose bias is not observable is an error (std::runtime_error
  /// naming it) rather than a map built on a meaningless bias.
  bool require_observable_bias = true;
  int overlap_iterations = 4;  ///< with kOverlap
  /// Every Wi-Fi scan of a recording inside its survey poses becomes a fingerprint of the map
  /// (wifi_fingerprints.hpp), for the Wi-Fi start of a walk with no position.
  bool wifi_fingerprints = true;
  /// Written to provenance.tool (e.g. "mfm_map build 0.1.0").
  std::string tool = "mfm::map::build_map";
};

/// A survey recording and the name it goes by in the map (meta.biases, provenance, messages).
struct SurveyRecording {
  std::string name;
  io::Recording recording;
};

/// What happened to one recording.
struct RecordingReport {
  std::string name;
  std::size_t poses = 0;                 ///< survey poses of the source
  SurveyPoseReport pose_report;          ///< the source used, control points, flagged points, pose sigmas
  std::size_t mag_samples = 0;           ///< magnetometer samples of the recording
  std::size_t field_samples = 0;         ///< of those, turned into field samples
  std::size_t skipped_outside_span = 0;  ///< outside the poses' span
  std::size_t skipped_in_gap = 0;        ///< in a pose gap
  Eigen::Vector3d bias_b_uT = Eigen::Vector3d::Zero();
  std::optional<MagCalibrationResult<double>> calibration;  ///< with BiasMode::kCalibrate
  std::string bias_verdict;  ///< describe_bias_verdict(), "zero (not calibrated)", or the overlap's
  std::size_t overlap_samples = 0;  ///< with kOverlap: samples compared with the others' map (last iteration)
  std::size_t wifi_scans = 0, wifi_fingerprints = 0;  ///< the recording's scans, and those made fingerprints
};

struct BuildMapReport {
  std::vector<RecordingReport> recordings;
  std::size_t field_samples = 0;  ///< pooled
  RasterStats cells;
  double width_m = 0, depth_m = 0;  ///< of the grid's footprint (nx * cell, ny * cell)
  double area_m2() const { return width_m * depth_m; }
  double cell_area_m2 = 0;          ///< area of one cell
  /// Area of the valid (measured + interpolated) and of the measured cells [m2].
  double valid_area_m2() const { return cell_area_m2 * (cells.measured_cells + cells.interpolated_cells); }
  double measured_area_m2() const { return cell_area_m2 * cells.measured_cells; }
  double survey_duration_s = 0;     ///< sum over the recordings of their poses' time span [s]
  std::size_t wifi_fingerprints = 0, wifi_access_points = 0;  ///< of the map's Wi-Fi database
  std::optional<FieldGpReport> gp;  ///< with the GP field model
};

/// Builds the map of one floor from survey recordings (their fields pooled into one grid).
/// The map's origin is the recordings' common geodetic origin (std::runtime_error if they differ;
/// none if they have none), its building the first non-empty one, meta.biases one entry per
/// recording (zero with BiasMode::kZero), provenance the tool, recordings, pose source and bias
/// mode. Throws std::runtime_error naming the recording that lacks the requested poses, has too
/// few, has no magnetometer sample in their span, or (see require_observable_bias) an unobservable
/// bias; std::invalid_argument for bad options (rasterize()) or no recordings.
MagneticMap build_map(const std::vector<SurveyRecording>& recordings, const BuildMapOptions& options,
                      BuildMapReport* report = nullptr);

}  // namespace mfm::map
