#include "mfm/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "mfm/io/text_file.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/types.hpp"
#include "mfm/version.hpp"

namespace mfm::sim {

namespace fs = std::filesystem;
using json = nlohmann::json;

World default_world(std::uint64_t seed, const AnomalyParams& anomalies, const FieldParams& field) {
  Rng rng(seed);
  Rng floor_rng = rng.fork(1);
  FloorPlan floor = default_floor();
  std::vector<Dipole> dipoles = draw_anomalies(floor, anomalies, field.earth_n_uT, floor_rng);
  Rng wifi_rng = rng.fork(2);
  std::vector<AccessPoint> aps = default_access_points(floor, wifi_rng);
  return World{floor, FieldModel(field, std::move(dipoles)), io::GeodeticOrigin{49.46115181, 11.11114911, 0.0},
               std::move(aps), WifiParams{}};
}

SurveyRoute survey_route(const FloorPlan& floor, double lane) {
  SurveyRoute r;
  auto& wp = r.plan.waypoints_m;
  auto& cp = r.control_points_m;
  const Rect& c = floor.corridor;
  const double y_east = c.y0_m + 0.75, y_west = c.y1_m - 0.75;  // two corridor lanes
  wp.push_back({c.x0_m + 1.0, y_east});
  cp.push_back(wp.back());
  // A room: in through the door, west along the near lane, S-shaped lanes (an even number, so
  // that the last one ends in the east), up the east side, and west along the near lane back to
  // the door. Every turn is a right angle: no hairpins.
  auto visit = [&](const Room& room, double y_corr) {
    const Rect& a = room.area;
    const double y_near = room.north ? a.y0_m + 1.0 : a.y1_m - 1.0;
    const double y_far = room.north ? a.y1_m - 1.0 : a.y0_m + 1.0;
    const double xw = a.x0_m + 0.8, xe = a.x1_m - 0.8;
    int n_lanes = static_cast<int>(std::ceil(std::abs(y_far - y_near) / lane)) + 1;
    if (n_lanes % 2) ++n_lanes;
    const double step = (y_far - y_near) / (n_lanes - 1);
    wp.push_back({room.door_m.x(), y_corr});
    wp.push_back(room.door_m);
    cp.push_back(room.door_m);
    wp.push_back({room.door_m.x(), y_near});
    wp.push_back({xw, y_near});
    for (int i = 1; i < n_lanes; ++i) {
      const double y = y_near + i * step;
      const bool eastward = i % 2 == 1;
      wp.push_back({eastward ? xw : xe, y});
      wp.push_back({eastward ? xe : xw, y});
    }
    wp.push_back({xe, y_near});
    wp.push_back({room.door_m.x(), y_near});
    wp.push_back(room.door_m);
    wp.push_back({room.door_m.x(), y_corr});
  };
  std::vector<const Room*> south, north;
  for (const Room& room : floor.rooms) (room.north ? north : south).push_back(&room);
  std::sort(south.begin(), south.end(), [](auto* a, auto* b) { return a->door_m.x() < b->door_m.x(); });
  std::sort(north.begin(), north.end(), [](auto* a, auto* b) { return a->door_m.x() > b->door_m.x(); });
  for (const Room* room : south) visit(*room, y_east);
  wp.push_back({c.x1_m - 1.0, y_east});
  wp.push_back({c.x1_m - 1.0, y_west});
  cp.push_back(wp.back());
  for (const Room* room : north) visit(*room, y_west);
  wp.push_back({c.x0_m + 3.0, y_west});  // room for the last stride
  cp.push_back(wp.back());
  r.plan.stand_start_s = 10.0;
  r.plan.speed_change_every_s = 20.0;
  r.plan.speed_change_rel = 0.1;
  return r;
}

WalkPlan test_route(const FloorPlan& floor, Rng& rng) {
  WalkPlan plan;
  auto& wp = plan.waypoints_m;
  const Rect& c = floor.corridor;
  const double yc = c.centre().y();
  const int nroom = static_cast<int>(floor.rooms.size());
  // Two rooms on opposite sides, some corridor in between.
  const Room& r1 = floor.rooms[static_cast<std::size_t>(rng.uniform() * nroom) % nroom];
  const Room* r2 = &r1;
  for (int k = 0; k < 50 && (r2->north == r1.north || std::abs(r2->door_m.x() - r1.door_m.x()) < 20); ++k)
    r2 = &floor.rooms[static_cast<std::size_t>(rng.uniform() * nroom) % nroom];
  const double start_side = rng.uniform() < 0.5 ? -1 : 1, start_dx = rng.uniform(15, 30);
  const double start_x = std::clamp(r1.door_m.x() + start_side * start_dx, 2.0, c.x1_m - 2.0);
  wp.push_back({start_x, yc + rng.uniform(-0.4, 0.4)});
  // An irregular loop round the room: points at increasing angle about the room's centre with
  // random radii, entered and left through the door, so that no turn is a hairpin.
  auto room_curve = [&](const Room& room) {
    const double sgn = room.north ? 1.0 : -1.0;
    const Rect& a = room.area;
    const Eigen::Vector2d approach(room.door_m.x(), room.door_m.y() + sgn * 1.0);
    wp.push_back({room.door_m.x(), yc + rng.uniform(-0.3, 0.3)});
    wp.push_back(room.door_m);
    wp.push_back(approach);
    const Eigen::Vector2d ctr = a.centre();
    const double door_angle = std::atan2(room.door_m.y() - ctr.y(), room.door_m.x() - ctr.x());
    const double rx = 0.5 * a.width() - 1.2, ry = 0.5 * a.depth() - 1.2;
    const int n = 5 + static_cast<int>(rng.uniform() * 4);
    const double dir = rng.uniform() < 0.5 ? 1.0 : -1.0;  // clockwise or not
    for (int k = 0; k < n; ++k) {
      const double ang = door_angle + dir * (0.9 + (2 * kPi<double> - 1.8) * (k + rng.uniform(-0.25, 0.25)) / (n - 1));
      const double r = rng.uniform(0.55, 1.0);
      wp.push_back({ctr.x() + r * rx * std::cos(ang), ctr.y() + r * ry * std::sin(ang)});
    }
    wp.push_back(approach);
    wp.push_back(room.door_m);
    wp.push_back({room.door_m.x(), yc + rng.uniform(-0.3, 0.3)});
  };
  room_curve(r1);
  room_curve(*r2);
  const double end_side = rng.uniform() < 0.5 ? -1 : 1, end_dx = rng.uniform(10, 25);
  const double end_x = std::clamp(r2->door_m.x() + end_side * end_dx, 3.0, c.x1_m - 3.0);
  wp.push_back({end_x, yc + rng.uniform(-0.4, 0.4)});
  plan.stand_start_s = 5.0;
  plan.speed_change_every_s = 12.0;
  plan.speed_change_rel = 0.15;
  plan.stops.push_back({rng.uniform(20.0, 40.0), rng.uniform(2.0, 5.0)});
  return plan;
}

namespace {


json vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }
json mat(const Eigen::Matrix3d& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) a.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return a;
}

// Samples an IMU triad at `rate` along a kinematics function; returns true times and the samples.
template <class KinFn>
void sample_imu(const KinFn& kin, double duration, const ImuSpec& spec, const ImuErrors& err, Rng& rng,
                std::vector<io::Vec3Sample>* acc, std::vector<io::Vec3Sample>* gyro, std::vector<io::ImuSample>* both,
                std::vector<io::PoseSample>* truth) {
  const double dt = 1.0 / spec.rate_hz;
  const double g = kStandardGravity_mps2<double>;
  const double sg = spec.gyro_noise_dps_rthz * kDegToRad<double> * std::sqrt(spec.rate_hz);
  const double sa = spec.acc_noise_ug_rthz * 1e-6 * g * std::sqrt(spec.rate_hz);
  const double rw_g = spec.gyro_bias_walk_dph_rths * kDegToRad<double> / 3600.0 * std::sqrt(dt);
  const double rw_a = spec.acc_bias_walk_mps2_rths * std::sqrt(dt);
  Eigen::Vector3d bg = err.gyro_bias_radps, ba = err.acc_bias_mps2;
  const double phase = rng.uniform(0, dt);
  double last_t = -1;
  for (double t = phase; t <= duration; t += dt) {
    const Kinematics k = kin(t);
    const Eigen::Vector3d f_b = k.C_b_n.transpose() * (k.a_n_mps2 + Eigen::Vector3d(0, 0, g));
    bg += rng.normal3(rw_g);
    ba += rng.normal3(rw_a);
    const Eigen::Vector3d f_m = err.acc_M * f_b + ba + rng.normal3(sa);
    const Eigen::Vector3d w_m = err.gyro_M * k.w_b_radps + bg + rng.normal3(sg);
    double ts = t + spec.time_jitter_s * rng.normal();
    if (ts <= last_t) ts = last_t + 1e-6;
    last_t = ts;
    if (acc) acc->push_back({ts, f_m});
    if (gyro) gyro->push_back({ts, w_m});
    if (both) both->push_back({ts, f_m, w_m});
    if (truth) truth->push_back({t, k.p_n_m, Eigen::Quaterniond(k.C_b_n)});
  }
}

}  // namespace

io::Recording simulate_recording(const World& world, const Walk& walk, const RecordingSpec& spec, Rng& rng) {
  if (!spec.phone) throw std::invalid_argument("simulate_recording: no phone profile");
  const PhoneProfile& ph = *spec.phone;
  io::Recording rec;
  rec.meta.device = {ph.manufacturer, ph.model, 0};
  rec.meta.origin = world.origin;
  rec.meta.building = "mfm_sim default floor";
  Rng imu_rng = rng.fork(11), mag_rng = rng.fork(12), foot_rng = rng.fork(13), lm_rng = rng.fork(14);
  // Wi-Fi from a copy of the landmarks' stream: the other streams (and `rng`) draw as before.
  Rng wifi_rng = Rng(lm_rng).fork(15);
  const ImuErrors imu_err = draw_imu_errors(ph.imu, imu_rng);
  const MagErrors mag_err = draw_mag_errors(ph, mag_rng);
  const double T = walk.duration_s();
  auto phone_kin = [&](double t) { return walk.phone(t); };
  sample_imu(phone_kin, T, ph.imu, imu_err, imu_rng, &rec.acc_mps2, &rec.gyro_radps, nullptr, &rec.truth);

  // Magnetometer: m = S C_n_b B_n(p) + h + noise, quantised.
  const double dtm = 1.0 / ph.mag_rate_hz;
  double last_t = -1;
  for (double t = mag_rng.uniform(0, dtm); t <= T; t += dtm) {
    const Kinematics k = walk.phone(t);
    const Eigen::Vector3d B_n = world.field.field(k.p_n_m);
    Eigen::Vector3d m = mag_err.soft_iron * (k.C_b_n.transpose() * B_n) + mag_err.hard_iron_uT +
                        mag_rng.normal3(ph.mag_noise_uT);
    if (ph.mag_quantum_uT > 0) m = (m / ph.mag_quantum_uT).array().round().matrix() * ph.mag_quantum_uT;
    double ts = t + ph.imu.time_jitter_s * mag_rng.normal();
    if (ts <= last_t) ts = last_t + 1e-6;
    last_t = ts;
    rec.mag_uT.push_back({ts, m});
    rec.truth_field_n_uT.push_back({t, B_n});
  }

  ImuErrors foot_err;
  if (spec.foot_imu) {
    const ImuSpec fs = foot_imu_spec();
    foot_err = draw_imu_errors(fs, foot_rng);
    auto foot_kin = [&](double t) { return walk.foot(t); };
    sample_imu(foot_kin, T, fs, foot_err, foot_rng, nullptr, nullptr, &rec.foot_imu, &rec.truth_foot);
  }

  // Landmarks: the marker's position, and the time the phone passed closest to it, as a walker
  // pressing a button on passing a marker would record it (with a timing error).
  std::vector<std::pair<double, Eigen::Vector2d>> track;  // phone positions at 20 Hz
  if (!spec.landmarks_m.empty())
    for (double t = 0; t <= T; t += 0.05) track.emplace_back(t, walk.phone(t).p_n_m.head<2>());
  for (const auto& pt : spec.landmarks_m) {
    double best_t = 0, best_d = 1e9;
    for (const auto& [t, p] : track)
      if ((p - pt).norm() < best_d) {
        best_d = (p - pt).norm();
        best_t = t;
      }
    const double t_rec = std::clamp(best_t + spec.landmark_time_sigma_s * lm_rng.normal(), 0.0, T);
    rec.landmarks.push_back({t_rec, pt, 0});
  }
  std::sort(rec.landmarks.begin(), rec.landmarks.end(), [](const auto& a, const auto& b) { return a.t_s < b.t_s; });

  const double wifi_offset_dB = world.wifi.phone_offset_sigma_dB * wifi_rng.normal();
  rec.wifi = simulate_scans(world.access_points, world.wifi, T, wifi_offset_dB, wifi_rng,
                            [&](double t) { return walk.phone(t).p_n_m; });

  json prov;
  prov["source_format"] = "mfm_sim";
  prov["generator"] = std::string("mfm_sim ") + kVersionString;
  prov["kind"] = spec.kind;
  prov["phone_profile"] = ph.name;
  prov["mag_hard_iron_uT"] = vec(mag_err.hard_iron_uT);
  prov["mag_soft_iron"] = mat(mag_err.soft_iron);
  prov["gyro_bias_radps"] = vec(imu_err.gyro_bias_radps);
  prov["acc_bias_mps2"] = vec(imu_err.acc_bias_mps2);
  prov["wifi_rss_offset_dB"] = wifi_offset_dB;
  const WalkerParams& w = walk.walker();
  prov["walker"] = {{"step_freq_hz", w.step_freq_hz}, {"step_length_m", w.step_length_m},
                    {"phone_pitch_deg", w.phone_pitch_deg}, {"phone_height_m", w.phone_height_m}};
  const std::vector<double> steps = walk.step_times();
  prov["distance_m"] = walk.distance_m(T);
  prov["steps"] = steps.size();
  prov["mean_step_length_m"] = steps.size() > 1 ? walk.distance_m(T) / double(steps.size()) : 0.0;
  rec.meta.provenance_json = prov.dump();
  return rec;
}

map::MagneticMap true_field_map(const World& world, double cell_m, double height_m) {
  GridGeometry<double> g;
  g.cell_m = cell_m;
  g.x0_m = world.floor.outline.x0_m + 0.5 * g.cell_m;
  g.y0_m = world.floor.outline.y0_m + 0.5 * g.cell_m;
  g.nx = static_cast<int>(std::floor(world.floor.outline.width() / g.cell_m));
  g.ny = static_cast<int>(std::floor(world.floor.outline.depth() / g.cell_m));
  map::MagneticMap truth = map::sample_map_from_field(g, [&](const Eigen::Vector2d& p) {
    return world.field.field(Eigen::Vector3d(p.x(), p.y(), height_m));
  });
  truth.meta.origin = world.origin;
  truth.meta.building = "mfm_sim default floor";
  return truth;
}

void write_scenario(const ScenarioOptions& opt, const fs::path& out_dir, bool overwrite,
                    const std::function<void(const std::string&)>& progress) {
  const World world = default_world(opt.seed);
  struct Job {
    std::string name;
    WalkPlan plan;
    RecordingSpec spec;
    WalkerParams walker;
    Rng rng;
  };
  std::vector<Job> jobs;
  if (opt.include_survey) {
    Rng r = Rng::stream(opt.survey_seed != 0 ? opt.survey_seed : opt.seed, 100);
    SurveyRoute sr = survey_route(world.floor, opt.lane_spacing_m);
    RecordingSpec spec{"survey", &phone_profile(opt.survey_phone), true, sr.control_points_m, 0.05};
    WalkerParams w = random_walker(r);
    jobs.push_back({"survey", sr.plan, spec, w, r.fork(1)});
  }
  for (std::size_t i = 0; i < opt.test_phones.size(); ++i)
    for (int k = 0; k < opt.tests_per_phone; ++k) {
      Rng r = Rng::stream(opt.seed, 1000 + i * 100 + static_cast<std::uint64_t>(k));
      WalkPlan plan = test_route(world.floor, r);
      RecordingSpec spec{"test", &phone_profile(opt.test_phones[i]), false, {}, 0.05};
      WalkerParams w = random_walker(r);
      jobs.push_back({"tests/" + opt.test_phones[i] + "_walk" + std::to_string(k + 1), plan, spec, w, r.fork(1)});
    }

  json scen;
  scen["format"] = "mfm-scenario";
  scen["format_version"] = 1;
  scen["seed"] = opt.seed;
  if (opt.survey_seed != 0) scen["survey_seed"] = opt.survey_seed;
  scen["generator"] = std::string("mfm_sim ") + kVersionString;
  scen["floor"] = {{"outline_m", {world.floor.outline.x0_m, world.floor.outline.y0_m, world.floor.outline.x1_m, world.floor.outline.y1_m}},
                   {"corridor_m", {world.floor.corridor.x0_m, world.floor.corridor.y0_m, world.floor.corridor.x1_m, world.floor.corridor.y1_m}},
                   {"rooms", world.floor.rooms.size()}};
  scen["field"] = {{"earth_n_uT", vec(world.field.params().earth_n_uT)},
                   {"building_n_uT", vec(world.field.params().building_n_uT)},
                   {"dipoles", world.field.dipoles().size()}};
  json recs = json::array();
  for (const auto& j : jobs) recs.push_back(j.name);
  scen["recordings"] = recs;

  io::write_directory_atomic(out_dir, overwrite, io::OutputKind::kScenario, [&](const fs::path& tmp) {
    fs::create_directories(tmp / "tests");
    std::mutex mu;
    std::size_t next = 0;
    std::exception_ptr error;
    auto worker = [&] {
      for (;;) {
        std::size_t i;
        {
          std::lock_guard<std::mutex> lock(mu);
          if (next >= jobs.size() || error) return;
          i = next++;
        }
        try {
          Job& j = jobs[i];
          Rng rng = j.rng;
          const Walk walk(j.plan, j.walker, rng);
          const io::Recording rec = simulate_recording(world, walk, j.spec, rng);
          io::write_recording(rec, tmp / j.name, false);
          std::lock_guard<std::mutex> lock(mu);
          if (progress) progress(j.name);
        } catch (...) {
          std::lock_guard<std::mutex> lock(mu);
          if (!error) error = std::current_exception();
        }
      }
    };
    const unsigned n = std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
    std::vector<std::thread> pool;
    for (unsigned k = 0; k < n; ++k) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
    // The true field as a map, for map-vs-truth comparisons (Table I against the truth).
    map::MagneticMap truth = true_field_map(world, opt.truth_map_cell_m, opt.truth_map_height_m);
    truth.meta.provenance_json = json{{"source", "mfm_sim true field"}, {"seed", opt.seed},
                                      {"height_m", opt.truth_map_height_m}}.dump();
    map::write_map(truth, tmp / "truth_map.json", false);
    io::write_file_atomic(tmp / "scenario.json", scen.dump(2) + "\n");
  });
}

}  // namespace mfm::sim
