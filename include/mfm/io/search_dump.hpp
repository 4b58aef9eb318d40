#pragma once
/// @file io/search_dump.hpp
/// Recorded candidate searches: the input of every search of a `mfm_locate` run (its map, its
/// matching parameters, and per search the anchored profile points, the position covariance and
/// heading sigma that set the window), written by `mfm_locate --dump-searches FILE` and replayed
/// by bench/bench_replay.cpp through the matcher, kernel against kernel. docs/formats.md.
///
/// The file is JSON; numbers are written with 17 significant digits, so that a search read back
/// is the recorded one bit for bit.

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "mfm/mag_profile.hpp"
#include "mfm/matcher.hpp"

namespace mfm::io {

/// One search's input (MagMatcher::prepare()'s arguments besides the map and the parameters).
struct RecordedSearch {
  double t_s = 0;                                          ///< time of the attempt [s]
  Eigen::Matrix2d P_search_xy_m2 = Eigen::Matrix2d::Zero();  ///< covariance that set the window [m^2]
  double heading_sigma_rad = 0;                            ///< heading sigma that set it [rad]
  std::vector<MagProfilePoint<double>> points;             ///< the anchored profile, oldest first
};

struct SearchDump {
  std::string recording;  ///< the recording located (as given)
  std::string map_file;   ///< the map searched, absolute
  MatchParams<double> params;
  std::vector<RecordedSearch> searches;
};

/// Writes `dump` to `path` atomically (an existing file only with `overwrite`). Throws
/// std::runtime_error on failure.
void write_search_dump(const SearchDump& dump, const std::filesystem::path& path, bool overwrite);

/// Reads a file written by write_search_dump(). Throws InputError naming the file and the field.
SearchDump read_search_dump(const std::filesystem::path& path);

}  // namespace mfm::io
