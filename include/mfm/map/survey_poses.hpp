#pragma once
/// @file map/survey_poses.hpp
/// Where the poses of a survey walk come from (the "survey poses" box of docs/architecture.md);
/// a pose stream is read at any time by pose_interpolator.hpp.
///
/// A pose source is one function from a recording to a pose stream q_b_n, p_n_m (ENU, the phone's
/// body origin). Map building (build_map.hpp) only ever calls survey_poses(); a new source (the
/// foot-mounted INS, the PDR smoother with landmarks) is a new PoseSource value, a case in
/// survey_poses() and its own function elsewhere in the library.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/map/pdr_smoother.hpp"
#include "mfm/map/pose_interpolator.hpp"
#include "mfm/map/ppos.hpp"
#include "mfm/pdr/pdr_run.hpp"

namespace mfm::map {

/// The pose sources that survey_poses() knows.
enum class PoseSource {
  kAuto,       ///< the best source the recording has: kFoot (foot IMU and >= 2 control points), else
               ///< kLandmarks (>= 2 landmarks), else kReference; never kTruth
  kReference,  ///< the recording's reference_poses.csv (an external pose source, e.g. a survey rig)
  kTruth,      ///< the recording's truth.csv: simulation only, to check map building without pose errors
  kLandmarks,  ///< the phone's own PDR held to the recording's landmarks (pdr_smoother.hpp)
  kFoot,       ///< P-POS: the foot-mounted INS held to the control points (landmarks), carried to the phone (ppos.hpp)
};

/// The command-line name of a source ("auto", "reference", "truth", "landmarks", "foot").
std::string pose_source_name(PoseSource source);
/// The source of a command-line name; throws std::invalid_argument listing the known names.
PoseSource parse_pose_source(const std::string& name);
/// All known command-line names, in enum order.
std::vector<std::string> pose_source_names();

/// Options of the pose sources (room for the parameters of the INS / smoother sources to come).
struct SurveyPoseOptions {
  PoseSource source = PoseSource::kAuto;
  PdrSmootherOptions landmarks;     ///< kLandmarks: the smoother
  pdr::PdrRunOptions landmarks_pdr; ///< kLandmarks: the PDR (its start is set from the first landmark)
  PposOptions foot;                 ///< kFoot: the P-POS smoother
};

/// The source kAuto picks for `rec` (see PoseSource::kAuto); `source` itself if it is not kAuto.
/// Throws std::runtime_error naming `recording_name` if the recording has none of them.
PoseSource resolve_pose_source(const io::Recording& rec, PoseSource source, const std::string& recording_name);

/// What a pose source reports besides the poses: the control points (landmarks) it was held to,
/// those it could not reconcile, and the smoother's uncertainty of the poses. Sources without a
/// smoother (reference, truth) leave the counts 0 and the statistics NaN.
struct SurveyPoseReport {
  PoseSource source = PoseSource::kReference;  ///< the source used (kAuto resolved)
  std::size_t control_points = 0;              ///< control points / landmarks used
  /// A control point the smoother could not reconcile (its residual beyond the source's flag limit).
  struct Flagged {
    double t_s = 0;                                  ///< when the walker passed it
    Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();  ///< the point (east, north) [m]
    double residual_m = 0;                           ///< |smoothed position - point| [m]
  };
  std::vector<Flagged> flagged;
  double residual_rms_m = std::numeric_limits<double>::quiet_NaN();  ///< RMS control-point residual, all points
  double sigma_median_m = std::numeric_limits<double>::quiet_NaN();  ///< per-pose horizontal sigma: median
  double sigma_max_m = std::numeric_limits<double>::quiet_NaN();     ///< and maximum
  double heading_sigma_median_rad = std::numeric_limits<double>::quiet_NaN();
  double heading_sigma_max_rad = std::numeric_limits<double>::quiet_NaN();
};

/// The survey poses of `rec` from the requested source (kAuto: resolve_pose_source()),
/// time-ordered (strictly increasing); `report` (may be null) gets what the source reports.
/// Throws std::runtime_error with a one-line message naming `recording_name` if the recording does
/// not hold what the source needs (e.g. "survey01: no reference poses (reference_poses.csv)").
std::vector<io::PoseSample> survey_poses(const io::Recording& rec, const SurveyPoseOptions& options,
                                         const std::string& recording_name, SurveyPoseReport* report = nullptr);

}  // namespace mfm::map
