#include "mfm/io/recording.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "mfm/io/csv.hpp"
#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "json_text.hpp"
#include "mfm/io/wifi_csv.hpp"

namespace mfm::io {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kFormatName = "mfm-recording";
constexpr const char* kNavFrame = kNavigationFrameName;
constexpr const char* kBodyFrame = "android_device";
constexpr const char* kQuatConvention = "q_b_n";

using Q = Quantity;
const std::vector<ColumnSpec> kAccSchema{{"t", Q::Time}, {"ax", Q::Acceleration}, {"ay", Q::Acceleration}, {"az", Q::Acceleration}};
const std::vector<ColumnSpec> kGyroSchema{{"t", Q::Time}, {"wx", Q::AngularRate}, {"wy", Q::AngularRate}, {"wz", Q::AngularRate}};
const std::vector<ColumnSpec> kMagSchema{{"t", Q::Time}, {"mx", Q::MagneticField}, {"my", Q::MagneticField}, {"mz", Q::MagneticField}};
const std::vector<ColumnSpec> kFootSchema{{"t", Q::Time},          {"ax", Q::Acceleration}, {"ay", Q::Acceleration},
                                          {"az", Q::Acceleration}, {"wx", Q::AngularRate},  {"wy", Q::AngularRate},
                                          {"wz", Q::AngularRate}};
const std::vector<ColumnSpec> kOrientationSchema{{"t", Q::Time}, {"qw", Q::Dimensionless}, {"qx", Q::Dimensionless},
                                                 {"qy", Q::Dimensionless}, {"qz", Q::Dimensionless}};
const std::vector<ColumnSpec> kLandmarkSchema{{"t", Q::Time}, {"x", Q::Length}, {"y", Q::Length}, {"floor", Q::Dimensionless}};
const std::vector<ColumnSpec> kPoseSchema{{"t", Q::Time},          {"x", Q::Length},        {"y", Q::Length},
                                          {"z", Q::Length},        {"qw", Q::Dimensionless}, {"qx", Q::Dimensionless},
                                          {"qy", Q::Dimensionless}, {"qz", Q::Dimensionless}};

const std::vector<ColumnSpec> kFieldSchema{{"t", Q::Time}, {"bx", Q::MagneticField}, {"by", Q::MagneticField}, {"bz", Q::MagneticField}};

// One stream of a recording: its key in meta.json, its file, its schema (none: a stream with its
// own reader, io/wifi_csv.hpp), required or not.
struct StreamDef {
  const char* key;
  const char* file;
  const std::vector<ColumnSpec>* schema;
  bool required;
};
const StreamDef kStreams[] = {
    {"acc", "acc.csv", &kAccSchema, true},
    {"gyro", "gyro.csv", &kGyroSchema, true},
    {"mag", "mag.csv", &kMagSchema, true},
    {"foot_imu", "foot_imu.csv", &kFootSchema, false},
    {"orientation", "orientation.csv", &kOrientationSchema, false},
    {"landmarks", "landmarks.csv", &kLandmarkSchema, false},
    {"reference_poses", "reference_poses.csv", &kPoseSchema, false},
    {"truth", "truth.csv", &kPoseSchema, false},
    {"truth_field", "truth_field.csv", &kFieldSchema, false},
    {"truth_foot", "truth_foot.csv", &kPoseSchema, false},
    {"wifi", "wifi.csv", nullptr, false},
};

// --- stream <-> table ----------------------------------------------------------------------

Eigen::Quaterniond quat_at(const Table& t, std::size_t r, std::size_t c0, const std::string& file,
                           const std::vector<ColumnSpec>& schema) {
  Eigen::Quaterniond q(t.at(r, c0), t.at(r, c0 + 1), t.at(r, c0 + 2), t.at(r, c0 + 3));
  const double n = q.norm();
  // Files carry quaternions to limited precision; more than that is not a rotation.
  if (std::abs(n - 1.0) > 1e-3)
    throw InputError(file, r + 2, std::string(schema[c0].name),
                     "quaternion norm " + std::to_string(n) + " is not 1 (tolerance 1e-3)");
  q.coeffs() /= n;
  return q;
}

std::vector<Vec3Sample> vec3_from(const Table& t) {
  std::vector<Vec3Sample> out(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r) out[r] = {t.at(r, 0), {t.at(r, 1), t.at(r, 2), t.at(r, 3)}};
  return out;
}

Table vec3_table(const std::vector<Vec3Sample>& s) {
  Table t;
  t.cols = 4;
  for (const auto& x : s) t.values.insert(t.values.end(), {x.t_s, x.v.x(), x.v.y(), x.v.z()});
  return t;
}

void push_quat(Table& t, const Eigen::Quaterniond& q) {
  t.values.insert(t.values.end(), {q.w(), q.x(), q.y(), q.z()});
}

std::vector<ImuSample> imu_from(const Table& t) {
  std::vector<ImuSample> out(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r)
    out[r] = {t.at(r, 0), {t.at(r, 1), t.at(r, 2), t.at(r, 3)}, {t.at(r, 4), t.at(r, 5), t.at(r, 6)}};
  return out;
}

Table imu_table(const std::vector<ImuSample>& s) {
  Table t;
  t.cols = 7;
  for (const auto& x : s)
    t.values.insert(t.values.end(), {x.t_s, x.acc_mps2.x(), x.acc_mps2.y(), x.acc_mps2.z(), x.gyro_radps.x(),
                                     x.gyro_radps.y(), x.gyro_radps.z()});
  return t;
}

std::vector<OrientationSample> orientation_from(const Table& t, const std::string& file) {
  std::vector<OrientationSample> out(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r) out[r] = {t.at(r, 0), quat_at(t, r, 1, file, kOrientationSchema)};
  return out;
}

Table orientation_table(const std::vector<OrientationSample>& s) {
  Table t;
  t.cols = 5;
  for (const auto& x : s) {
    t.values.push_back(x.t_s);
    push_quat(t, x.q_b_n);
  }
  return t;
}

std::vector<Landmark> landmarks_from(const Table& t, const std::string& file) {
  std::vector<Landmark> out(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r) {
    const double f = t.at(r, 3);
    if (f != std::round(f) || std::abs(f) > 1000)
      throw InputError(file, r + 2, "floor", "expected an integer floor number, got " + std::to_string(f));
    out[r] = {t.at(r, 0), {t.at(r, 1), t.at(r, 2)}, static_cast<int>(f)};
  }
  return out;
}

Table landmark_table(const std::vector<Landmark>& s) {
  Table t;
  t.cols = 4;
  for (const auto& x : s) t.values.insert(t.values.end(), {x.t_s, x.p_n_m.x(), x.p_n_m.y(), double(x.floor)});
  return t;
}

std::vector<PoseSample> poses_from(const Table& t, const std::string& file) {
  std::vector<PoseSample> out(t.rows());
  for (std::size_t r = 0; r < t.rows(); ++r)
    out[r] = {t.at(r, 0), {t.at(r, 1), t.at(r, 2), t.at(r, 3)}, quat_at(t, r, 4, file, kPoseSchema)};
  return out;
}

Table pose_table(const std::vector<PoseSample>& s) {
  Table t;
  t.cols = 8;
  for (const auto& x : s) {
    t.values.insert(t.values.end(), {x.t_s, x.p_n_m.x(), x.p_n_m.y(), x.p_n_m.z()});
    push_quat(t, x.q_b_n);
  }
  return t;
}

// --- meta.json -----------------------------------------------------------------------------

[[noreturn]] void meta_error(const std::string& file, const std::string& field, const std::string& msg) {
  throw InputError(file, 0, field, msg);
}

const json& member(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const auto it = obj.find(key);
  if (it == obj.end()) meta_error(file, path + key, "missing");
  return *it;
}

std::string get_string(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const json& v = member(obj, key, path, file);
  if (!v.is_string()) meta_error(file, path + key, "expected a string");
  return v.get<std::string>();
}

double get_number(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const json& v = member(obj, key, path, file);
  if (!v.is_number()) meta_error(file, path + key, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) meta_error(file, path + key, "expected a finite number");
  return d;
}

void check_keys(const json& obj, std::initializer_list<const char*> allowed, const std::string& path,
                const std::string& file) {
  for (const auto& item : obj.items()) {
    const std::string& k = item.key();
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; }))
      meta_error(file, path + k, "unknown key");
  }
}

}  // namespace

double median_rate_hz(const std::vector<double>& t_s) {
  if (t_s.size() < 2) return 0.0;
  std::vector<double> dt(t_s.size() - 1);
  for (std::size_t i = 0; i + 1 < t_s.size(); ++i) dt[i] = t_s[i + 1] - t_s[i];
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  const double med = dt[dt.size() / 2];
  return med > 0 ? 1.0 / med : 0.0;
}

Recording read_recording(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw InputError(dir.string(), 0, "", "not a recording directory (expected a folder with meta.json)");
  const std::string meta_file = (dir / "meta.json").string();
  if (!fs::exists(meta_file, ec)) throw InputError(meta_file, 0, "", "missing (every recording has a meta.json)");
  json j;
  try {
    j = detail::parse_json(read_text_file(meta_file));
  } catch (const InputError&) {
    throw;
  } catch (const std::runtime_error& e) {
    meta_error(meta_file, "", std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) meta_error(meta_file, "", "expected a JSON object");
  check_keys(j, {"format", "format_version", "device", "origin", "building", "frames", "streams", "provenance"}, "",
             meta_file);
  if (get_string(j, "format", "", meta_file) != kFormatName)
    meta_error(meta_file, "format", std::string("not an mfm recording (expected \"") + kFormatName + "\")");
  const json& ver = member(j, "format_version", "", meta_file);
  if (!ver.is_number_integer()) meta_error(meta_file, "format_version", "expected an integer");
  if (ver.get<int>() != kRecordingFormatVersion)
    meta_error(meta_file, "format_version",
               "version " + std::to_string(ver.get<int>()) + " is not supported (this build reads version " +
                   std::to_string(kRecordingFormatVersion) + ")");

  Recording rec;
  const json& dev = member(j, "device", "", meta_file);
  if (!dev.is_object()) meta_error(meta_file, "device", "expected an object");
  check_keys(dev, {"manufacturer", "model", "android_api"}, "device.", meta_file);
  rec.meta.device.manufacturer = get_string(dev, "manufacturer", "device.", meta_file);
  rec.meta.device.model = get_string(dev, "model", "device.", meta_file);
  const json& api = member(dev, "android_api", "device.", meta_file);
  if (!api.is_number_integer()) meta_error(meta_file, "device.android_api", "expected an integer (0 if unknown)");
  rec.meta.device.android_api = api.get<int>();

  if (j.contains("origin") && !j["origin"].is_null()) {
    const json& o = j["origin"];
    if (!o.is_object()) meta_error(meta_file, "origin", "expected an object or null");
    check_keys(o, {"lat_deg", "lon_deg", "height_m"}, "origin.", meta_file);
    GeodeticOrigin g{get_number(o, "lat_deg", "origin.", meta_file), get_number(o, "lon_deg", "origin.", meta_file),
                     get_number(o, "height_m", "origin.", meta_file)};
    if (std::abs(g.lat_deg) > 90) meta_error(meta_file, "origin.lat_deg", "latitude outside [-90, 90]");
    if (std::abs(g.lon_deg) > 180) meta_error(meta_file, "origin.lon_deg", "longitude outside [-180, 180]");
    rec.meta.origin = g;
  }
  if (j.contains("building")) rec.meta.building = get_string(j, "building", "", meta_file);

  const json& frames = member(j, "frames", "", meta_file);
  if (!frames.is_object()) meta_error(meta_file, "frames", "expected an object");
  check_keys(frames, {"navigation", "body", "quaternion"}, "frames.", meta_file);
  if (get_string(frames, "navigation", "frames.", meta_file) != kNavFrame)
    meta_error(meta_file, "frames.navigation", std::string("unsupported frame (this build reads \"") + kNavFrame + "\")");
  if (get_string(frames, "body", "frames.", meta_file) != kBodyFrame)
    meta_error(meta_file, "frames.body", std::string("unsupported frame (this build reads \"") + kBodyFrame + "\")");
  if (get_string(frames, "quaternion", "frames.", meta_file) != kQuatConvention)
    meta_error(meta_file, "frames.quaternion",
               std::string("unsupported convention (this build reads \"") + kQuatConvention + "\")");

  if (j.contains("provenance")) {
    if (!j["provenance"].is_object()) meta_error(meta_file, "provenance", "expected an object");
    rec.meta.provenance_json = j["provenance"].dump();
  }

  const json& streams = member(j, "streams", "", meta_file);
  if (!streams.is_object()) meta_error(meta_file, "streams", "expected an object");
  std::vector<const char*> keys;
  for (const auto& s : kStreams) keys.push_back(s.key);
  for (const auto& item : streams.items()) {
    const std::string& k = item.key();
    const json& v = item.value();
    if (std::find_if(keys.begin(), keys.end(), [&](const char* a) { return k == a; }) == keys.end())
      meta_error(meta_file, "streams." + k, "unknown stream");
    if (!v.is_object()) meta_error(meta_file, "streams." + k, "expected an object");
    check_keys(v, {"file", "rate_hz"}, "streams." + k + ".", meta_file);
  }

  for (const auto& s : kStreams) {
    const fs::path file = dir / s.file;
    const bool listed = streams.contains(s.key);
    const bool present = fs::exists(file, ec);
    if (s.required && !listed) meta_error(meta_file, std::string("streams.") + s.key, "missing (required stream)");
    if (listed && !present) throw InputError(file.string(), 0, "", "missing (listed in meta.json)");
    if (!listed && present) meta_error(meta_file, std::string("streams.") + s.key, std::string("missing: ") + s.file + " exists but is not listed");
    if (!listed) continue;
    const std::string fname = get_string(streams[s.key], "file", std::string("streams.") + s.key + ".", meta_file);
    if (fname != s.file)
      meta_error(meta_file, std::string("streams.") + s.key + ".file", std::string("expected \"") + s.file + "\"");
    const std::string key = s.key;
    if (key == "wifi") {
      rec.wifi = parse_wifi_csv(read_text_file(file), file.string());
      continue;
    }
    const Table t = read_csv(file, *s.schema);
    if (key == "acc") rec.acc_mps2 = vec3_from(t);
    else if (key == "gyro") rec.gyro_radps = vec3_from(t);
    else if (key == "mag") rec.mag_uT = vec3_from(t);
    else if (key == "foot_imu") rec.foot_imu = imu_from(t);
    else if (key == "orientation") rec.orientation = orientation_from(t, file.string());
    else if (key == "landmarks") rec.landmarks = landmarks_from(t, file.string());
    else if (key == "reference_poses") rec.reference_poses = poses_from(t, file.string());
    else if (key == "truth") rec.truth = poses_from(t, file.string());
    else if (key == "truth_field") rec.truth_field_n_uT = vec3_from(t);
    else if (key == "truth_foot") rec.truth_foot = poses_from(t, file.string());
  }
  return rec;
}

void write_recording(const Recording& rec, const fs::path& dir, bool overwrite) {
  struct Out {
    const StreamDef* def;
    Table table;
    std::vector<double> t;
  };
  std::vector<Out> outs;
  auto add = [&](const char* key, Table t, std::vector<double> times) {
    for (const auto& s : kStreams)
      if (std::string(s.key) == key) {
        if (t.values.empty() && !s.required) return;
        outs.push_back({&s, std::move(t), std::move(times)});
      }
  };
  add("acc", vec3_table(rec.acc_mps2), times_of(rec.acc_mps2));
  add("gyro", vec3_table(rec.gyro_radps), times_of(rec.gyro_radps));
  add("mag", vec3_table(rec.mag_uT), times_of(rec.mag_uT));
  add("foot_imu", imu_table(rec.foot_imu), times_of(rec.foot_imu));
  add("orientation", orientation_table(rec.orientation), times_of(rec.orientation));
  add("landmarks", landmark_table(rec.landmarks), times_of(rec.landmarks));
  add("reference_poses", pose_table(rec.reference_poses), times_of(rec.reference_poses));
  add("truth", pose_table(rec.truth), times_of(rec.truth));
  add("truth_field", vec3_table(rec.truth_field_n_uT), times_of(rec.truth_field_n_uT));
  add("truth_foot", pose_table(rec.truth_foot), times_of(rec.truth_foot));

  json streams = json::object();
  std::vector<std::pair<std::string, std::string>> files;
  if (!rec.wifi.empty()) {
    streams["wifi"] = {{"file", "wifi.csv"}, {"rate_hz", wifi_scan_rate_hz(rec.wifi)}};
    files.emplace_back("wifi.csv", format_wifi_csv(rec.wifi));
  }
  json j;
  j["format"] = kFormatName;
  j["format_version"] = kRecordingFormatVersion;
  j["device"] = {{"manufacturer", rec.meta.device.manufacturer},
                 {"model", rec.meta.device.model},
                 {"android_api", rec.meta.device.android_api}};
  if (rec.meta.origin)
    j["origin"] = {{"lat_deg", rec.meta.origin->lat_deg},
                   {"lon_deg", rec.meta.origin->lon_deg},
                   {"height_m", rec.meta.origin->height_m}};
  else
    j["origin"] = nullptr;
  j["building"] = rec.meta.building;
  j["frames"] = {{"navigation", kNavFrame}, {"body", kBodyFrame}, {"quaternion", kQuatConvention}};
  for (const auto& o : outs) {
    const std::string text = format_csv(o.table, *o.def->schema);
    // Everything written must read back: the writer checks its output with the reader.
    parse_csv(text, *o.def->schema, (dir / o.def->file).string());
    streams[o.def->key] = {{"file", o.def->file}, {"rate_hz", median_rate_hz(o.t)}};
    files.emplace_back(o.def->file, text);
  }
  j["streams"] = streams;
  try {
    j["provenance"] = json::parse(rec.meta.provenance_json);
  } catch (const json::parse_error& e) {
    throw std::runtime_error(std::string("write_recording: provenance is not valid JSON: ") + e.what());
  }
  if (!j["provenance"].is_object()) throw std::runtime_error("write_recording: provenance must be a JSON object");
  files.emplace_back("meta.json", j.dump(2) + "\n");

  write_directory_atomic(dir, overwrite, OutputKind::kRecording, [&](const fs::path& tmp) {
    for (const auto& [name, text] : files) write_file_atomic(tmp / name, text);
  });
}

}  // namespace mfm::io
