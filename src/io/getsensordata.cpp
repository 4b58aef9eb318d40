#include "mfm/io/getsensordata.hpp"

#include <GeographicLib/LocalCartesian.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "mfm/frames.hpp"
#include "mfm/io/csv.hpp"
#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/wifi_csv.hpp"
#include "mfm/version.hpp"

namespace mfm::io {

namespace {

// Field names as GetSensorData's own header names them, for error messages.
constexpr std::string_view kAcceFields[] = {"AppTimestamp", "SensorTimestamp", "Acc_X", "Acc_Y", "Acc_Z"};
constexpr std::string_view kGyroFields[] = {"AppTimestamp", "SensorTimestamp", "Gyr_X", "Gyr_Y", "Gyr_Z"};
constexpr std::string_view kMagnFields[] = {"AppTimestamp", "SensorTimestamp", "Mag_X", "Mag_Y", "Mag_Z"};
constexpr std::string_view kAhrsFields[] = {"AppTimestamp", "SensorTimestamp", "PitchX", "RollY", "YawZ",
                                            "Quat(2)",      "Quat(3)",         "Quat(4)"};
constexpr std::string_view kWifiFields[] = {"AppTimestamp", "SensorTimeStamp", "Name_SSID", "MAC_BSSID", "Frequency", "RSS(dBm)"};
constexpr std::string_view kPosiFields[] = {"Timestamp", "Counter", "Latitude", "Longitude", "floor ID", "Building ID"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// A timed 3-vector (or 6 values for AHRS) on the sensor clock, with its App time.
struct RawSample {
  double app_s;
  double sensor_s;
  double v[6];
};

struct RawStream {
  explicit RawStream(std::string n) : name(std::move(n)) {}
  std::string name;
  std::vector<RawSample> s;
  std::size_t last_line = 0;
  std::string_view last_record;  // the previous record's text (in the file's buffer)
  std::size_t duplicates = 0;    // byte-identical repeats of the previous record, dropped
  std::size_t clock_outliers = 0;  // samples whose App time is far off the others' (not used for the offset)
  std::map<int, std::size_t> accuracy_counts;            // Android's accuracy flag (0 unreliable .. 3 high)
  std::vector<std::pair<double, int>> accuracy_changes;   // (App time, new flag), from the first sample
};

class Parser {
 public:
  Parser(std::string label) : label_(std::move(label)) {}

  // Splits a record at ';' (dropping the record type) into fields_; keeps the record's text.
  void split(std::string_view line) {
    fields_.clear();
    record_ = line;
    std::size_t start = line.find(';');
    while (start != std::string_view::npos) {
      const std::size_t next = line.find(';', start + 1);
      fields_.push_back(trim(line.substr(start + 1, next == std::string_view::npos ? next : next - start - 1)));
      start = next;
    }
  }

  template <std::size_t N>
  double number(std::size_t i, const std::string_view (&names)[N]) const {
    if (i >= fields_.size())
      throw InputError(label_, line_, std::string(names[i]),
                       "missing field (record has " + std::to_string(fields_.size()) + " fields)");
    return parse_number(fields_[i], names[i]);
  }

  double parse_number(std::string_view s, std::string_view name) const {
    double v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || ec != std::errc() || ptr != s.data() + s.size())
      throw InputError(label_, line_, std::string(name), "expected a number, got '" + std::string(s) + "'");
    if (!std::isfinite(v))
      throw InputError(label_, line_, std::string(name), "expected a finite number, got '" + std::string(s) + "'");
    return v;
  }

  // A value beyond the physical range of its quantity (csv.hpp) is refused like a non-number.
  double bounded(double v, std::size_t i, std::string_view name, Quantity q) const {
    if (!(std::abs(v) <= physical_limit(q)))
      throw InputError(label_, line_, std::string(name), physical_range_message(fields_[i], q));
    return v;
  }

  // `q`: the quantity of the values (acceleration, angular rate, field; dimensionless for AHRS).
  // A record byte-identical to the stream's previous one (loggers write such repeats) is dropped
  // and counted; a repeated sensor time with other values is an error.
  template <std::size_t N>
  void sample(RawStream& st, const std::string_view (&names)[N], Quantity q) {
    if (!st.s.empty() && record_ == st.last_record) {
      ++st.duplicates;
      return;
    }
    RawSample r{bounded(number(0, names), 0, names[0], Quantity::Time),
                bounded(number(1, names), 1, names[1], Quantity::Time),
                {0, 0, 0, 0, 0, 0}};
    for (std::size_t k = 2; k < N; ++k) r.v[k - 2] = bounded(number(k, names), k, names[k], q);
    if (!st.s.empty() && !(r.sensor_s > st.s.back().sensor_s))
      throw InputError(label_, line_, "SensorTimestamp",
                       std::string(st.name) + " sensor time " + std::string(fields_[1]) +
                           (r.sensor_s == st.s.back().sensor_s ? " repeats" : " goes backwards") +
                           " (previous " + st.name + " record at line " + std::to_string(st.last_line) + ")");
    st.s.push_back(r);
    st.last_line = line_;
    st.last_record = record_;
    if (fields_.size() > N) {  // the optional Accuracy(integer) column
      int acc = -1;
      const std::string_view a = fields_[N];
      if (std::from_chars(a.data(), a.data() + a.size(), acc).ec == std::errc()) {
        ++st.accuracy_counts[acc];
        if (st.accuracy_changes.empty() || st.accuracy_changes.back().second != acc)
          st.accuracy_changes.emplace_back(r.app_s, acc);
      }
    }
  }

  std::string label_;
  std::size_t line_ = 0;
  std::vector<std::string_view> fields_;
  std::string_view record_;
};

std::string header_value(std::string_view line, std::string_view key) {
  const std::size_t k = line.find(key);
  if (k == std::string_view::npos) return {};
  return std::string(trim(line.substr(k + key.size())));
}

}  // namespace

Recording import_getsensordata(const std::filesystem::path& logfile, const GetSensorDataOptions& options,
                               GetSensorDataReport* report) {
  return parse_getsensordata(read_text_file(logfile), logfile.string(), logfile.filename().string(), options, report);
}

Recording parse_getsensordata(const std::string& text, const std::string& label, const std::string& source_file,
                              const GetSensorDataOptions& options, GetSensorDataReport* report) {
  if (text.empty()) throw InputError(label, 0, "", "empty file");
  GetSensorDataReport rep;
  Recording rec;
  nlohmann::json prov;
  prov["source_format"] = "GetSensorData";
  prov["source_file"] = source_file;
  prov["importer"] = std::string("mfm_import getsensordata ") + kVersionString;

  Parser p(label);
  RawStream acce("ACCE"), gyro("GYRO"), magn("MAGN"), ahrs("AHRS");
  struct Posi {
    double t, lat, lon;
    int floor;
    std::string building;
    std::size_t line;
  };
  std::vector<Posi> posi;
  std::size_t wifi_scan_line = 0;  // first line of the current Wi-Fi scan

  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string_view line = trim(std::string_view(text).substr(start, end - start));
    start = end + 1;
    ++p.line_;
    if (line.empty()) continue;
    if (line.front() == '%') {
      // Header text is kept (meta.json, provenance): well-formed UTF-8 only.
      if (!valid_utf8(line)) throw InputError(label, p.line_, "header", "not valid UTF-8 text");
      if (auto v = header_value(line, "Manufacturer:"); !v.empty()) rec.meta.device.manufacturer = v;
      else if (auto m = header_value(line, "Model:"); !m.empty()) rec.meta.device.model = m;
      else if (auto a = header_value(line, "API Android version:"); !a.empty()) {
        int api = 0;
        const auto r = std::from_chars(a.data(), a.data() + a.size(), api);
        if (r.ec == std::errc()) rec.meta.device.android_api = api;
      } else if (auto rel = header_value(line, "Android version Release:"); !rel.empty())
        prov["android_release"] = rel;
      else if (auto d = header_value(line, "Date of creation:"); !d.empty())
        prov["source_created"] = d;
      else if (line.rfind("% Version ", 0) == 0)
        prov["source_version"] = std::string(trim(line.substr(10)));
      continue;
    }
    const std::string_view type = line.substr(0, line.find(';'));
    if (type == "WIFI") {
      // WIFI;AppTimestamp;SensorTimeStamp;Name_SSID;MAC_BSSID;Frequency;RSS: the readings of one scan
      // share its App time. The SSID is free text (it may hold ';'), so the last three fields are read
      // from the end.
      p.split(line);
      if (p.fields_.size() < 6)
        throw InputError(label, p.line_, "", "WIFI record has " + std::to_string(p.fields_.size()) + " fields (expected 6)");
      const std::size_t n = p.fields_.size();
      WifiReading r;
      r.t_s = p.bounded(p.number(0, kWifiFields), 0, kWifiFields[0], Quantity::Time);
      const auto b = parse_bssid(p.fields_[n - 3]);
      if (!b)
        throw InputError(label, p.line_, "MAC_BSSID", "expected six hex pairs separated by ':', got '" +
                                                           std::string(p.fields_[n - 3].substr(0, 40)) + "'");
      r.bssid = *b;
      r.freq_MHz = p.parse_number(p.fields_[n - 2], kWifiFields[4]);
      if (!(r.freq_MHz > 0 && r.freq_MHz <= kMaxWifiFreqMHz))
        throw InputError(label, p.line_, "Frequency", "outside (0, " + std::to_string(int(kMaxWifiFreqMHz)) + "] MHz");
      r.rss_dBm = p.parse_number(p.fields_[n - 1], kWifiFields[5]);
      if (r.rss_dBm < kMinWifiRssDbm || r.rss_dBm > kMaxWifiRssDbm)
        throw InputError(label, p.line_, "RSS(dBm)", "outside [" + std::to_string(int(kMinWifiRssDbm)) + ", " +
                                                         std::to_string(int(kMaxWifiRssDbm)) + "] dBm");
      if (!rec.wifi.empty() && r.t_s < rec.wifi.back().t_s)
        throw InputError(label, p.line_, "AppTimestamp", "WIFI time goes backwards (previous scan at line " +
                                                            std::to_string(wifi_scan_line) + ")");
      if (rec.wifi.empty() || r.t_s != rec.wifi.back().t_s) wifi_scan_line = p.line_;
      for (auto it = rec.wifi.rbegin(); it != rec.wifi.rend() && it->t_s == r.t_s; ++it)
        if (it->bssid == r.bssid)
          throw InputError(label, p.line_, "MAC_BSSID", format_bssid(r.bssid) + " heard twice in the scan of line " +
                                                             std::to_string(wifi_scan_line));
      rec.wifi.push_back(r);
    } else if (type == "ACCE" || type == "GYRO" || type == "MAGN" || type == "AHRS" || type == "POSI") {
      p.split(line);
      if (type == "ACCE") p.sample(acce, kAcceFields, Quantity::Acceleration);
      else if (type == "GYRO") p.sample(gyro, kGyroFields, Quantity::AngularRate);
      else if (type == "MAGN") p.sample(magn, kMagnFields, Quantity::MagneticField);
      else if (type == "AHRS") p.sample(ahrs, kAhrsFields, Quantity::Dimensionless);
      else {
        Posi x{p.bounded(p.number(0, kPosiFields), 0, kPosiFields[0], Quantity::Time), p.number(2, kPosiFields), p.number(3, kPosiFields), 0, "", p.line_};
        const double fl = p.number(4, kPosiFields);
        if (fl != std::round(fl))
          throw InputError(label, p.line_, "floor ID", "expected an integer, got '" + std::string(p.fields_[4]) + "'");
        // (found by fuzzing: a floor of 8.5e12 was cast to int, undefined behaviour)
        if (std::abs(fl) > 1000) throw InputError(label, p.line_, "floor ID", "outside [-1000, 1000]");
        x.floor = static_cast<int>(fl);
        if (std::abs(x.lat) > 90) throw InputError(label, p.line_, "Latitude", "outside [-90, 90] degrees");
        if (std::abs(x.lon) > 180) throw InputError(label, p.line_, "Longitude", "outside [-180, 180] degrees");
        if (p.fields_.size() > 5) {
          if (!valid_utf8(p.fields_[5])) throw InputError(label, p.line_, "building ID", "not valid UTF-8 text");
          x.building = std::string(p.fields_[5]);
        }
        if (!posi.empty() && !(x.t > posi.back().t))
          throw InputError(label, p.line_, "Timestamp",
                           "landmark time does not increase (previous POSI at line " + std::to_string(posi.back().line) + ")");
        posi.push_back(x);
      }
    } else {
      // Record types this importer does not use (BLE4, GNSS, PRES, SOUN, ...).
      const bool plausible = !type.empty() && type.size() <= 8 &&
                             std::all_of(type.begin(), type.end(), [](char c) { return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); });
      if (!plausible)
        throw InputError(label, p.line_, "", "not a GetSensorData record: '" + std::string(line.substr(0, 40)) + "'");
      ++rep.skipped_records[std::string(type)];
    }
  }
  rep.lines = p.line_;
  if (text.back() != '\n' && rep.lines > 0) {
    // GetSensorData ends every record with a newline: a last line without one was cut off. The
    // record parsed above if it was complete, but a cut number could still look like a number.
    throw InputError(label, rep.lines, "", "truncated last line (no newline at end of file)");
  }

  // Map the accurate sensor clocks onto the common App clock.
  // The offset is the smallest App - Sensor difference (delivery latency is never negative), among
  // the samples whose difference is within kClockTolerance below the median: one glitched App
  // timestamp (seconds early) does not move the whole stream. Those left out are counted.
  auto to_app_clock = [&](RawStream& st) -> double {
    if (st.s.empty()) return 0;
    std::vector<double> d(st.s.size());
    for (std::size_t i = 0; i < st.s.size(); ++i) d[i] = st.s[i].app_s - st.s[i].sensor_s;
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    constexpr double kClockTolerance = 0.5;  // [s]: far more than any delivery jitter seen
    double off = std::numeric_limits<double>::infinity();
    st.clock_outliers = 0;
    for (const double x : d) {
      if (x < median - kClockTolerance) {
        ++st.clock_outliers;
        continue;
      }
      off = std::min(off, x);
    }
    double gap = 0;
    for (std::size_t i = 1; i < st.s.size(); ++i) gap = std::max(gap, st.s[i].sensor_s - st.s[i - 1].sensor_s);
    rep.clock_offset_s[st.name] = off;
    rep.max_gap_s[st.name] = gap;
    return off;
  };
  for (RawStream* st : {&acce, &gyro, &magn})
    if (st->s.empty()) throw InputError(label, 0, st->name, "no " + st->name + " records (required stream)");
  auto vec3 = [&](RawStream& st, std::vector<Vec3Sample>& out) {
    const double off = to_app_clock(st);
    out.resize(st.s.size());
    for (std::size_t i = 0; i < st.s.size(); ++i)
      out[i] = {st.s[i].sensor_s + off, {st.s[i].v[0], st.s[i].v[1], st.s[i].v[2]}};
  };
  vec3(acce, rec.acc_mps2);
  vec3(gyro, rec.gyro_radps);
  vec3(magn, rec.mag_uT);
  if (!ahrs.s.empty()) {
    const double off = to_app_clock(ahrs);
    rec.orientation.resize(ahrs.s.size());
    for (std::size_t i = 0; i < ahrs.s.size(); ++i) {
      const auto& r = ahrs.s[i];
      rec.orientation[i] = {r.sensor_s + off, q_b_n_from_android_rotation_vector(r.v[3], r.v[4], r.v[5])};
    }
  }

  GeographicLib::LocalCartesian enu(options.origin.lat_deg, options.origin.lon_deg, options.origin.height_m);
  std::vector<std::string> buildings;
  for (const auto& x : posi) {
    double e = 0, n = 0, u = 0;
    enu.Forward(x.lat, x.lon, options.origin.height_m, e, n, u);
    rec.landmarks.push_back({x.t, {e, n}, x.floor});
    if (std::find(buildings.begin(), buildings.end(), x.building) == buildings.end()) buildings.push_back(x.building);
  }
  if (buildings.size() == 1) rec.meta.building = buildings.front();
  else if (buildings.size() > 1) prov["buildings"] = buildings;

  rec.meta.origin = options.origin;
  prov["clock"] =
      "AppTimestamp; sensor samples at SensorTimestamp + per-stream offset min(AppTimestamp - SensorTimestamp) "
      "over the samples within 0.5 s below its median";
  prov["clock_offset_s"] = rep.clock_offset_s;
  nlohmann::json dups = nlohmann::json::object(), outl = nlohmann::json::object();
  for (const RawStream* st : {&acce, &gyro, &magn, &ahrs}) {
    if (st->duplicates) dups[st->name] = st->duplicates;
    if (st->clock_outliers) outl[st->name] = st->clock_outliers;
    rep.duplicates[st->name] = st->duplicates;
    rep.clock_outliers[st->name] = st->clock_outliers;
  }
  prov["duplicate_records_dropped"] = dups;
  prov["clock_outliers"] = outl;
  prov["skipped_records"] = rep.skipped_records;
  prov["wifi_readings"] = rec.wifi.size();
  // GetSensorData's MAGN is Android's TYPE_MAGNETIC_FIELD: the OS removes its own hard-iron
  // estimate once the accuracy flag reaches 3; before that the stream can be far off.
  nlohmann::json acc = nlohmann::json::object();
  for (const auto& [k, n] : magn.accuracy_counts) acc[std::to_string(k)] = n;
  prov["magn_accuracy_counts"] = acc;
  nlohmann::json changes = nlohmann::json::array();
  for (const auto& [t, a] : magn.accuracy_changes) changes.push_back({t, a});
  prov["magn_accuracy_changes"] = changes;  // [App time, flag] whenever the flag changes
  rec.meta.provenance_json = prov.dump();
  if (report) *report = rep;
  return rec;
}

}  // namespace mfm::io
