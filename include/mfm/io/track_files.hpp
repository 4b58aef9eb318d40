#pragma once
/// @file io/track_files.hpp
/// The files of a positioning run: the trajectory CSV and the match log CSV (docs/formats.md,
/// "Trajectory file" and "Match log"): the trajectory's writer and reader, the match log's writer,
/// and the names their columns use for the
/// core's enums.

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/locator.hpp"

namespace mfm::io {

/// "aligning", "still", "walking", "moving".
const char* motion_name(PdrMotion m);
/// "none", "waiting", "coasting", "matched", "pending", "rejected", "off-map", "flat", "failed",
/// "mag-fault".
const char* match_state_name(MatchState s);
/// "" (not an Ok match), "fix", "reseat", "pending", "rejected", "edge".
const char* match_decision_name(MatchDecision d);
/// "ok", "profile-too-short", "off-map", "flat", "invalid".
const char* match_status_name(MatchStatus s);

/// A horizontal trajectory: times [s] and positions in n (x east, y north) [m].
struct Trajectory {
  std::vector<double> t_s;
  std::vector<Eigen::Vector2d> p_n_m;
};

/// Reads a trajectory CSV (the file write_track_csv writes, or any with them): columns t_s, x_m,
/// y_m are required, the others (heading, sigma, mode, ...) are ignored. Time must increase
/// strictly. Throws InputError naming the file, line and column.
Trajectory read_track_csv(const std::filesystem::path& csv);

/// Writes the trajectory CSV: t_s, x_m, y_m, then lat_deg, lon_deg if `origin` is given,
/// heading_deg (compass, clockwise from north), heading_sigma_deg, sigma_m, step_scale, mode
/// (`mode_name`), motion, match, match_score. Atomic; an existing file is an error unless
/// `overwrite`.
void write_track_csv(const std::vector<LocatorEpoch<double>>& epochs, const std::filesystem::path& path,
                     const std::string& mode_name, const std::optional<GeodeticOrigin>& origin, bool overwrite);

/// Writes the match log: t_s, status, accepted, fix_x_m, fix_y_m, prior_x_m, prior_y_m,
/// fix_sigma_m (sqrt of the largest eigenvalue of R), prior_sigma_m, nis, best_score,
/// second_score, sigma0_uT, dx_m, dy_m, dtheta_deg, ds, candidates, heading_sigma_deg,
/// heading_change_deg, decision, chain, nis_pose, at_edge, window_m, widened. Atomic; an existing
/// file is an error unless `overwrite`.
void write_match_log_csv(const std::vector<LocatorEvent<double>>& events, const std::filesystem::path& path,
                         bool overwrite);

}  // namespace mfm::io
