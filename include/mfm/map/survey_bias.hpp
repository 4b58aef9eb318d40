#pragma once
/// @file map/survey_bias.hpp
/// The magnetometer bias of a survey recording for map building: the core's Eqs. 1-5
/// (mfm/mag_calibration.hpp) fed with the survey poses at the magnetometer's times.

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/mag_calibration.hpp"

namespace mfm::map {

struct RecordingBiasOptions {
  /// Passed to calibrate_mag_bias(): what is known of the field (none, its up component, all of
  /// it), Eq. 4's threshold, and the conditioning below which the bias is declared unobservable.
  MagCalibrationOptions<double> calibration;
  /// Magnetometer samples inside a gap between poses longer than this are not used [s].
  double max_pose_gap_s = 0.5;
};

struct RecordingBias {
  /// The core's result: bias_b_uT, field_n_uT (the mean field), observable, conditioning,
  /// error_gain, weak_bias_b, residual_rms_uT, iterations, converged, samples.
  MagCalibrationResult<double> calibration;
  std::size_t skipped = 0;  ///< magnetometer samples outside the poses' span or in a pose gap
};

/// Eqs. 1-5 over the magnetometer samples of a survey with C_b_n,i slerped from `poses` at each
/// sample's time (the same samples field_samples_from_poses() uses). Throws std::invalid_argument
/// as field_samples_from_poses() (too few poses, non-finite input, max_pose_gap_s not > 0), and if
/// no magnetometer sample falls in the poses' span.
RecordingBias calibrate_recording_bias(const std::vector<io::PoseSample>& poses,
                                       const std::vector<io::Vec3Sample>& mag_b_uT,
                                       const RecordingBiasOptions& options = {});

/// One line saying whether the bias can be used: "observable (conditioning 0.231, error gain 2.1,
/// residual 1.52 uT)" or "NOT OBSERVABLE (conditioning 0.0004 < 0.01, weak bias direction in b
/// (0.00, 0.77, 0.64): ...)".
std::string describe_bias_verdict(const MagCalibrationResult<double>& calibration,
                                  const MagCalibrationOptions<double>& options = {});

}  // namespace mfm::map
