#pragma once
/// @file eval/field_stats.hpp
/// Statistics of the magnetic field along a walk: how strong it is, how much it varies and over
/// what distance (correlation length), from a field profile B_n(s) against distance walked.
///
/// Definitions (all on the profile resampled uniformly in distance, so that every metre weighs the
/// same whatever the walking speed and however long the walker stood still):
/// - Resampling: B_n is linearly interpolated, component by component, at s_0 + j * step_m for
///   j = 0 .. floor((s_last - s_0) / step_m). Samples with the same s (standing still, a zero-length
///   segment) are first replaced by their mean.
/// - magnitude |B|, vertical B_up (the z of ENU), horizontal |(B_east, B_north)|: mean and standard
///   deviation (population: divided by the sample count) over the resampled profile.
/// - Normalised autocorrelation of a series x_j (mean removed, d_j = x_j - mean):
///   r(L) = sum_{j=0}^{N-1-L} d_j d_{j+L} / sum_j d_j^2 (the biased estimator, positive
///   semi-definite, r(0) = 1). The correlation length is the lag L * step_m at which r first falls
///   below 1/e, linearly interpolated between the two lags around the crossing. NaN if the series
///   is constant or r never falls below 1/e.
/// - (a) raw: the correlation length of |B| with its mean removed.
/// - (b) detrended: |B| minus its centred moving average over trend_window_m (2h + 1 samples,
///   h = round(trend_window_m / (2 step_m))). Only samples whose full window lies inside the profile
///   are kept (h at each end are dropped), so that a linear trend is removed exactly. Its standard
///   deviation and correlation length (after removing the residual's mean) are reported; NaN if the
///   profile is shorter than 2h + 2 samples.

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/mag_calibration.hpp"

namespace mfm::eval {

/// The field in n (ENU: east, north, up) [uT] against distance walked s [m] (non-decreasing).
struct FieldProfile {
  std::vector<double> s_m;
  std::vector<Eigen::Vector3d> B_n_uT;
};

struct FieldStatsOptions {
  double step_m = 0.1;            ///< resampling step in distance [m], > 0
  double trend_window_m = 10.0;   ///< moving-average window of the trend [m], > 0
};

struct FieldStats {
  std::size_t samples = 0;   ///< resampled samples
  double length_m = 0;       ///< s_last - s_0
  double mean_magnitude_uT = 0, std_magnitude_uT = 0;
  double mean_vertical_uT = 0, std_vertical_uT = 0;      ///< up component (negative: field points down)
  double mean_horizontal_uT = 0, std_horizontal_uT = 0;
  double corr_length_m = 0;                  ///< (a) of |B|, mean removed; NaN if undefined
  std::size_t detrended_samples = 0;         ///< samples kept after detrending
  double std_magnitude_detrended_uT = 0;     ///< (b) std of |B| minus its moving average
  double corr_length_detrended_m = 0;        ///< (b) correlation length of that residual
};

/// The statistics above. Throws std::invalid_argument if the sizes differ, there are fewer than two
/// samples, s decreases somewhere, a value is not finite, or an option is not positive.
FieldStats field_stats(const FieldProfile& profile, const FieldStatsOptions& options = {});

/// The profile resampled at a fixed distance step (as field_stats does it; same preconditions).
FieldProfile resample_profile(const FieldProfile& profile, double step_m);

/// Correlation length [m] of a series sampled every step_m (definition above); NaN if undefined.
double correlation_length(const std::vector<double>& x, double step_m);

/// Profile of a simulated recording: the true field (`truth_field_n_uT`) against the cumulative
/// horizontal path length of `truth`, with the truth position and distance linearly interpolated
/// at each field sample's time (field samples outside truth's time span are dropped). Throws
/// std::invalid_argument if either stream is missing or fewer than two samples remain.
FieldProfile profile_from_truth(const io::Recording& rec);

/// Magnetometer bias of a real recording by Eqs. 1-5 (mag_calibration.hpp) over exactly the samples
/// profile_from_landmarks() uses: magnetometer samples between the first and the last landmark and
/// within the span of `rec.orientation`, with C_b_n slerped from the phone's own orientation
/// estimate at each sample's time. Report `observable` and `error_gain` with any figure derived
/// from it: a phone held in a fixed pose and only turned about the vertical leaves the bias along
/// the body's up direction undetermined (unless options give a vertical or full reference).
/// Throws std::invalid_argument if there are fewer than two landmarks, no orientation, or no
/// magnetometer sample in the span.
MagCalibrationResult<double> calibrate_mag_over_landmarks(const io::Recording& rec,
                                                          const MagCalibrationOptions<double>& options = {});

/// Profile of a real recording walked through landmarks: B_n = C_b_n (m_b - bias_b_uT) (Eq. 5) at
/// each magnetometer sample of the span described above, C_b_n slerped from `rec.orientation`.
/// The horizontal position is linearly interpolated in time between consecutive landmarks, and s
/// is the distance along the polyline of landmarks so interpolated. This is approximate: it assumes
/// a straight walk at constant speed between landmarks (turns and speed changes between two landmarks
/// are not seen). Two consecutive landmarks at the same position (the same point pressed twice) give
/// a zero-length segment: s stays constant over it and field_stats() averages those samples; two
/// landmarks at the same time are a zero-duration segment that no sample falls in. Landmarks are
/// taken in time order; floors are ignored (distance is horizontal).
/// Note: the orientation is Android's rotation vector, whose heading comes from Android's own
/// magnetometer calibration; the heading of the horizontal field in n is therefore not independent
/// of the magnetometer. Magnitude does not depend on the attitude; the vertical part depends on its
/// tilt only. Throws std::invalid_argument as calibrate_mag_over_landmarks().
FieldProfile profile_from_landmarks(const io::Recording& rec, const Eigen::Vector3d& bias_b_uT);

}  // namespace mfm::eval
