#pragma once
/// @file sim/scenario.hpp
/// Simulated recordings: routes over the floor, sensor sampling, and the default scenario
/// (one survey walk and 8 phones x 2 test walks, as the paper's tests).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/sim/field_model.hpp"
#include "mfm/sim/floor.hpp"
#include "mfm/sim/sensors.hpp"
#include "mfm/sim/walker.hpp"
#include "mfm/sim/wifi.hpp"

namespace mfm::sim {

/// A floor and its field.
struct World {
  FloorPlan floor;
  FieldModel field;
  io::GeodeticOrigin origin;  ///< where the simulated floor's local frame is placed on the globe
  std::vector<AccessPoint> access_points;  ///< Wi-Fi (sim/wifi.hpp)
  WifiParams wifi;
};

/// The default world for a seed: the default floor, the Earth's field at the origin (49 uT,
/// inclination 65 deg, declination 3 deg: the IPIN building's), anomalies drawn from `anomalies`,
/// and the default access points (drawn from a stream of their own: the field does not change).
World default_world(std::uint64_t seed, const AnomalyParams& anomalies = {}, const FieldParams& field = {});

/// The survey route: along the corridor, into every room, S-shaped lanes at most `lane_spacing_m`
/// apart, and the control points (one at each room's door, the corridor's ends and the start).
struct SurveyRoute {
  WalkPlan plan;
  std::vector<Eigen::Vector2d> control_points_m;
};
SurveyRoute survey_route(const FloorPlan& floor, double lane_spacing_m = 1.8);

/// A test route: straight corridor walking and irregular curves in two rooms.
WalkPlan test_route(const FloorPlan& floor, Rng& rng);

/// What to record.
struct RecordingSpec {
  std::string kind;  ///< "survey" or "test"
  const PhoneProfile* phone = nullptr;
  bool foot_imu = false;
  std::vector<Eigen::Vector2d> landmarks_m;  ///< points whose passing is recorded as landmarks
  double landmark_time_sigma_s = 0.05;       ///< the walker's button-press timing error
};

/// Simulates one recording of a walk: phone IMU and magnetometer with the phone's errors, the
/// foot IMU if asked, landmarks at the body's true position when passing the given points,
/// truth (phone pose at the IMU rate, foot pose, true field at the magnetometer times), Wi-Fi scans
/// of the world's access points (with a phone RSS offset drawn per recording), and the drawn
/// errors in the provenance.
io::Recording simulate_recording(const World& world, const Walk& walk, const RecordingSpec& spec, Rng& rng);

struct ScenarioOptions {
  std::uint64_t seed = 1;
  std::vector<std::string> test_phones{"pixel2", "pixel3", "mi8", "mate20", "oneplus6t", "galaxy_s6", "galaxy_s10", "honor_v10"};
  int tests_per_phone = 2;
  std::string survey_phone = "pixel2";
  /// Seed of the survey walk (walker, sensor noise and biases); 0: `seed`. The floor and its field
  /// always come from `seed`, so surveys with different survey seeds (and phones) walk one field:
  /// the paper's Table I (maps of one floor from different phones).
  std::uint64_t survey_seed = 0;
  bool include_survey = true;       ///< write the survey walk (the longest part by far)
  double lane_spacing_m = 1.8;
  double truth_map_cell_m = 0.3;    ///< cell of the true-field map written beside the recordings
  double truth_map_height_m = 1.3;  ///< height above the floor at which the true field is mapped
};

/// The true field of `world` as a map: cells of `cell_m` over the floor's outline (cell (0, 0)
/// centred half a cell in from its south-west corner), sampled at `height_m` above the floor;
/// origin and building set, no provenance.
map::MagneticMap true_field_map(const World& world, double cell_m, double height_m);

/// Writes the default scenario under `out_dir`: survey/, tests/<phone>_walk<k>/, truth_map.json (the
/// true field sampled at the cell centres over the floor at `truth_map_height_m`) and scenario.json.
/// `progress` (may be empty) is told each recording's name as it is written.
void write_scenario(const ScenarioOptions& options, const std::filesystem::path& out_dir, bool overwrite,
                    const std::function<void(const std::string&)>& progress);

}  // namespace mfm::sim
