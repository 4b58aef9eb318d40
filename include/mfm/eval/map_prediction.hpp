#pragma once
/// @file eval/map_prediction.hpp
/// How well a map predicts the field measured along another walk (real-data check of map building,
/// e.g. the Aalto robot data): the map's bilinear lookup (Eq. 20) against the nearest cell's value
/// and against a map-free baseline, the mean field.

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "mfm/eval/stats.hpp"
#include "mfm/io/field_samples.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"

namespace mfm::eval {

/// Error statistics of a field prediction per component: errors are predicted - measured [uT];
/// `magnitude` is |B_predicted| - |B_measured|.
struct FieldErrorStats {
  ErrorStats x, y, z, magnitude;
};

/// Errors of three predictors on the test samples that the map covers.
struct FieldPredictionResult {
  std::size_t test_samples = 0;
  /// Test samples where the bilinear lookup is Ok (inside the hull of the cell centres, all
  /// touched cells valid). Every predictor is scored on exactly these samples.
  std::size_t covered = 0;
  double coverage() const { return test_samples ? double(covered) / double(test_samples) : 0.0; }
  FieldErrorStats bilinear;    ///< MagneticMap::view().lookup() (Eq. 20)
  FieldErrorStats nearest;     ///< the value of the cell containing the point (GridGeometry::cell_of)
  FieldErrorStats mean_field;  ///< the constant `mean_field_uT`
  /// The mean-field baseline on all test samples (covered or not), for reference.
  FieldErrorStats mean_field_all;
};

/// Mean of the samples' fields (component by component). Throws std::invalid_argument if empty.
Eigen::Vector3d mean_field(const std::vector<io::FieldSample>& samples);

/// Mean field of the map's valid cells (a map-free baseline that uses no test data). Throws
/// std::invalid_argument if the map has no valid cell.
Eigen::Vector3d map_mean_field(const map::MagneticMap& map);

/// The true field along a simulated recording: one sample per truth_field.csv sample, at the true
/// phone position (truth.csv, interpolated at its time); samples outside truth's span are dropped.
/// Throws std::invalid_argument if the recording has no truth or no truth field (a real log).
std::vector<io::FieldSample> true_field_samples(const io::Recording& rec);

/// Scores the map's predictions along `test` (see FieldPredictionResult). `mean_field_uT` is the
/// baseline's constant (typically mean_field() of the training samples).
FieldPredictionResult evaluate_field_prediction(const map::MagneticMap& map, const std::vector<io::FieldSample>& test,
                                                const Eigen::Vector3d& mean_field_uT);

}  // namespace mfm::eval
