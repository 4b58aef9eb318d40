// The GetSensorData importer, on a hand-made log and on a real IPIN 2023 log.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "mfm/io/error.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/wifi_csv.hpp"
#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using mfm::io::InputError;

constexpr double kLat0 = 49.46115181, kLon0 = 11.11114911;  // the IPIN 2023 origin (data README)

// Local east/north [m] of a point near the origin by the first-order WGS-84 formulas: independent
// of GeographicLib, accurate to well below a millimetre within 100 m.
void local_en(double lat, double lon, double& e, double& n) {
  const double a = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f);
  const double phi = kLat0 * M_PI / 180, s2 = std::sin(phi) * std::sin(phi);
  const double M = a * (1 - e2) / std::pow(1 - e2 * s2, 1.5), N = a / std::sqrt(1 - e2 * s2);
  n = (lat - kLat0) * M_PI / 180 * M;
  e = (lon - kLon0) * M_PI / 180 * N * std::cos(phi);
}

fs::path write_log(const std::string& name, const std::string& body) {
  const fs::path dir = mfm::test::scratch_dir("gsd_" + name);
  const fs::path file = dir / "log.txt";
  std::ofstream(file, std::ios::binary) << body;
  return file;
}

const std::string kLogHeader =
    "% LogFile created by the 'GetSensorData' App for Android.\n"
    "% Version 2.21 July 2021\n"
    "% Manufacturer:            \tsamsung\n"
    "% Model:                   \tSM-TEST\n"
    "% API Android version:     \t26\n";

// Two samples of each stream; sensor clock 1000 s ahead of the App clock, App latency 2-5 ms.
const std::string kLogBody =
    "ACCE;0.105;1000.100;0.1;8.0;6.0;3\n"
    "GYRO;0.103;1000.101;0.01;0.02;0.03;3\n"
    "MAGN;0.104;1000.100;-2.1;-34.1;-45.4;0\n"
    "AHRS;0.106;1000.100;50.0;0.0;0.0;0.42261826;0.0;0.0;3\n"
    "WIFI;0.2;1000.2;SSID;20:23:00:00:00:01;2437;-60\n"
    "WIFI;0.2;1000.19;a;b;c;20:23:00:00:AB:15;5180;-71.5\n"
    "POSI;0.15;1;49.46115181;11.11114911;0;100\n"
    "ACCE;0.123;1000.120;0.2;8.1;6.1;3\n"
    "GYRO;0.115;1000.111;0.02;0.03;0.04;3\n"
    "MAGN;0.128;1000.120;-2.2;-34.2;-45.5;0\n"
    "AHRS;0.124;1000.120;50.0;0.0;0.0;0.42261826;0.0;0.0;3\n"
    "BLE4;0.3;iBeacon;BE:AC:20:23:00:01;-90;0;1;1;1111\n"
    "WIFI;0.3;1000.3;SSID;20:23:00:00:00:01;2437;-62\n"
    "POSI;0.25;2;49.46125181;11.11114911;-2;100\n";

mfm::io::GetSensorDataOptions ipin_origin() {
  mfm::io::GetSensorDataOptions o;
  o.origin = {kLat0, kLon0, 0.0};
  return o;
}

TEST(GetSensorData, ImportsHandMadeLog) {
  const fs::path f = write_log("ok", kLogHeader + kLogBody);
  mfm::io::GetSensorDataReport rep;
  const auto rec = mfm::io::import_getsensordata(f, ipin_origin(), &rep);
  EXPECT_EQ(rec.meta.device.manufacturer, "samsung");
  EXPECT_EQ(rec.meta.device.model, "SM-TEST");
  EXPECT_EQ(rec.meta.device.android_api, 26);
  EXPECT_EQ(rec.meta.building, "100");
  ASSERT_EQ(rec.acc_mps2.size(), 2u);
  ASSERT_EQ(rec.gyro_radps.size(), 2u);
  ASSERT_EQ(rec.mag_uT.size(), 2u);
  ASSERT_EQ(rec.orientation.size(), 2u);
  // Sensor time + min(App - Sensor): ACCE offsets are -999.995 and -999.997 -> -999.997.
  EXPECT_NEAR(rep.clock_offset_s.at("ACCE"), -999.997, 1e-9);
  EXPECT_NEAR(rec.acc_mps2[0].t_s, 0.103, 1e-9);
  EXPECT_NEAR(rec.acc_mps2[1].t_s, 0.123, 1e-9);
  EXPECT_NEAR(rec.gyro_radps[1].t_s - rec.gyro_radps[0].t_s, 0.010, 1e-9);  // sensor spacing kept
  EXPECT_EQ(rec.mag_uT[1].v, Eigen::Vector3d(-2.2, -34.2, -45.5));
  // AHRS 50 deg pitch: q = (cos 25, sin 25, 0, 0).
  EXPECT_NEAR(rec.orientation[0].q_b_n.w(), std::cos(25 * M_PI / 180), 1e-6);
  // Landmarks: the origin itself, then 0.0001 deg north = 11.12 m, on floor -2.
  ASSERT_EQ(rec.landmarks.size(), 2u);
  EXPECT_NEAR(rec.landmarks[0].p_n_m.norm(), 0.0, 1e-9);
  EXPECT_NEAR(rec.landmarks[1].p_n_m.x(), 0.0, 1e-6);
  EXPECT_NEAR(rec.landmarks[1].p_n_m.y(), 11.12, 0.01);
  EXPECT_EQ(rec.landmarks[1].floor, -2);
  EXPECT_EQ(rec.landmarks[1].t_s, 0.25);
  // Wi-Fi: two scans at their App times; the SSID is free text (';' in it), BSSIDs read from the end.
  ASSERT_EQ(rec.wifi.size(), 3u);
  EXPECT_EQ(rec.wifi[0].t_s, 0.2);
  EXPECT_EQ(rec.wifi[1].t_s, 0.2);
  EXPECT_EQ(rec.wifi[2].t_s, 0.3);
  EXPECT_EQ(mfm::io::format_bssid(rec.wifi[1].bssid), "20:23:00:00:ab:15");
  EXPECT_EQ(rec.wifi[1].freq_MHz, 5180);
  EXPECT_EQ(rec.wifi[1].rss_dBm, -71.5);
  EXPECT_EQ(rep.skipped_records.count("WIFI"), 0u);
  EXPECT_EQ(rep.skipped_records.at("BLE4"), 1u);
}

void expect_import_error(const std::string& name, const std::string& body, std::size_t line, const std::string& field,
                         const std::string& what) {
  const fs::path f = write_log(name, body);
  try {
    mfm::io::import_getsensordata(f, ipin_origin());
    FAIL() << "accepted bad log " << name;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), f.string());
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(e.message().find(what), std::string::npos) << e.what();
  }
}

// Line numbers below count the 5 header lines.
TEST(GetSensorDataBadInput, NonNumber) {
  expect_import_error("nan", kLogHeader + "ACCE;0.1;1000.1;0.1;abc;6.0;3\n", 6, "Acc_Y", "expected a number");
}
TEST(GetSensorDataBadInput, NotFinite) {
  expect_import_error("inf", kLogHeader + "MAGN;0.1;1000.1;0.1;inf;6.0;3\n", 6, "Mag_Y", "finite");
}
// Kept text (the header's device names, a landmark's building) must be UTF-8: it goes into
// meta.json (found by fuzzing: a byte 0xFF in a header line ended the importer in a JSON library
// exception). Valid multi-byte text is kept.
TEST(GetSensorDataBadInput, TextThatIsNotUtf8) {
  expect_import_error("latin1", kLogHeader + "% Model: Caf\xe9 phone\nACCE;0.1;1000.1;0;0;9.8;3\n", 6, "header",
                      "not valid UTF-8");
  expect_import_error("building", kLogHeader + "POSI;0.1;1;49.46;11.11;0;B\xff\n", 6, "building ID", "not valid UTF-8");
  const fs::path f = write_log("utf8", kLogHeader + "% Model: Caf\xc3\xa9 \xe2\x82\xac phone\n" + kLogBody);
  EXPECT_EQ(mfm::io::import_getsensordata(f, ipin_origin()).meta.device.model, "Caf\xc3\xa9 \xe2\x82\xac phone");
}
TEST(GetSensorDataBadInput, FloorBeyondAnyBuilding) {
  expect_import_error("floor", kLogHeader + "POSI;0.1;1;49.46;11.11;8503330000000;100\n", 6, "floor ID", "outside");
}
TEST(TextFile, Utf8Validity) {
  using mfm::io::valid_utf8;
  EXPECT_TRUE(valid_utf8(""));
  EXPECT_TRUE(valid_utf8("plain ASCII"));
  EXPECT_TRUE(valid_utf8("\xc3\xa9\xe2\x82\xac\xf0\x9f\x98\x80"));  // e-acute, euro, an emoji
  EXPECT_FALSE(valid_utf8("\xff"));
  EXPECT_FALSE(valid_utf8("\xc3"));              // cut short
  EXPECT_FALSE(valid_utf8("\xc0\xaf"));          // overlong
  EXPECT_FALSE(valid_utf8("\xe0\x80\xaf"));      // overlong
  EXPECT_FALSE(valid_utf8("\xed\xa0\x80"));      // a surrogate
  EXPECT_FALSE(valid_utf8("\xf4\x90\x80\x80"));  // beyond U+10FFFF
  EXPECT_FALSE(valid_utf8("a\x80" "b"));         // a lone continuation byte
}
TEST(GetSensorDataBadInput, MissingField) {
  expect_import_error("short", kLogHeader + "GYRO;0.1;1000.1;0.1;0.2\n", 6, "Gyr_Z", "missing field");
}
TEST(GetSensorDataBadInput, SensorTimeGoesBackwards) {
  expect_import_error("back", kLogHeader + "ACCE;0.1;1000.2;0;0;0;3\nACCE;0.2;1000.1;0;0;0;3\n", 7,
                      "SensorTimestamp", "goes backwards");
}
TEST(GetSensorDataBadInput, SensorTimeRepeats) {
  expect_import_error("repeat", kLogHeader + "ACCE;0.1;1000.2;0;0;0;3\nACCE;0.2;1000.2;0;0;0;3\n", 7,
                      "SensorTimestamp", "repeats");
}
TEST(GetSensorDataBadInput, MissingRequiredStream) {
  expect_import_error("nomag", kLogHeader + "ACCE;0.1;1000.1;0;0;0;3\nGYRO;0.1;1000.1;0;0;0;3\n", 0, "MAGN",
                      "no MAGN records");
}
TEST(GetSensorDataBadInput, TruncatedLastLine) {
  expect_import_error("trunc", kLogHeader + kLogBody + "ACCE;0.2;1000.3;0.1;8.0;6", 20, "", "truncated last line");
}
TEST(GetSensorDataBadInput, NotAGetSensorDataFile) {
  expect_import_error("garbage", "t_s,ax_mps2\n1,2\n", 1, "", "not a GetSensorData record");
}
TEST(GetSensorDataBadInput, WifiRecords) {
  expect_import_error("wifi_mac", kLogHeader + "WIFI;0.2;1000.2;SSID;20:23:00:00:01;2437;-60\n", 6, "MAC_BSSID",
                      "six hex pairs");
  expect_import_error("wifi_rss", kLogHeader + "WIFI;0.2;1000.2;SSID;20:23:00:00:00:01;2437;-600\n", 6, "RSS(dBm)",
                      "outside");
  expect_import_error("wifi_freq", kLogHeader + "WIFI;0.2;1000.2;SSID;20:23:00:00:00:01;x;-60\n", 6, "Frequency",
                      "expected a number");
  expect_import_error("wifi_short", kLogHeader + "WIFI;0.2;1000.2;20:23:00:00:00:01;-60\n", 6, "", "fields");
  expect_import_error("wifi_twice",
                      kLogHeader + "WIFI;0.2;1000.2;A;20:23:00:00:00:01;2437;-60\nWIFI;0.2;1000.2;B;20:23:00:00:00:01;2437;-61\n",
                      7, "MAC_BSSID", "heard twice");
  expect_import_error("wifi_back",
                      kLogHeader + "WIFI;0.3;1000.2;A;20:23:00:00:00:01;2437;-60\nWIFI;0.2;1000.2;B;20:23:00:00:00:02;2437;-61\n",
                      7, "AppTimestamp", "backwards");
}
TEST(GetSensorDataBadInput, ValueBeyondThePhysicalRange) {
  expect_import_error("acc_huge", kLogHeader + "ACCE;0.1;1000.1;0.1;1e308;6.0;3\n", 6, "Acc_Y", "outside the physical range");
  expect_import_error("gyro_huge", kLogHeader + "GYRO;0.1;1000.1;0.1;0.2;-500;3\n", 6, "Gyr_Z", "outside the physical range");
  expect_import_error("mag_nT", kLogHeader + "MAGN;0.1;1000.1;-2100;-34100;-45400;3\n", 6, "Mag_Y", "outside the physical range");
  expect_import_error("time_huge", kLogHeader + "ACCE;0.1;1.7e308;0.1;8;6.0;3\n", 6, "SensorTimestamp",
                      "outside the physical range");
  expect_import_error("wifi_time", kLogHeader + "WIFI;1e300;1000.2;SSID;20:23:00:00:00:01;2437;-60\n", 6, "AppTimestamp",
                      "outside the physical range");
}
// Real loggers write byte-identical repeats of a record: dropped and counted, not refused. A repeat
// of the sensor time with other values stays an error (SensorTimeRepeats).
TEST(GetSensorData, ByteIdenticalRepeatsAreDroppedAndCounted) {
  const std::string dup = "ACCE;0.123;1000.120;0.2;8.1;6.1;3\n";
  const std::string body = kLogBody.substr(0, kLogBody.find(dup) + dup.size()) + dup + dup +
                           kLogBody.substr(kLogBody.find(dup) + dup.size());
  mfm::io::GetSensorDataReport rep;
  const auto rec = mfm::io::import_getsensordata(write_log("dup", kLogHeader + body), ipin_origin(), &rep);
  ASSERT_EQ(rec.acc_mps2.size(), 2u);
  EXPECT_EQ(rep.duplicates.at("ACCE"), 2u);
  EXPECT_EQ(rep.duplicates.at("GYRO"), 0u);
  const auto prov = nlohmann::json::parse(rec.meta.provenance_json);
  EXPECT_EQ(prov["duplicate_records_dropped"]["ACCE"], 2);
}
// The clock offset is the least delivery latency, but one record whose App time is seconds early
// (a glitch) does not move the stream: it is left out of the offset and counted.
TEST(GetSensorData, OneGlitchedAppTimeDoesNotShiftTheStream) {
  std::string body;
  char line[128];
  for (int i = 0; i < 50; ++i) {
    const double sensor = 1000.0 + 0.01 * i, app = sensor - 1000.0 + 0.003 + 0.001 * (i % 3);
    const double app_rec = i == 20 ? app - 4.0 : app;  // the glitch
    std::snprintf(line, sizeof line, "ACCE;%.3f;%.3f;0.1;8.0;6.0;3\nGYRO;%.3f;%.3f;0.01;0.02;0.03;3\nMAGN;%.3f;%.3f;-2;-34;-45;3\n",
                  app_rec, sensor, app, sensor, app, sensor);
    body += line;
  }
  mfm::io::GetSensorDataReport rep;
  const auto rec = mfm::io::import_getsensordata(write_log("glitch", kLogHeader + body), ipin_origin(), &rep);
  EXPECT_NEAR(rep.clock_offset_s.at("ACCE"), -1000.0 + 0.003, 1e-9);
  EXPECT_NEAR(rec.acc_mps2.front().t_s, rec.gyro_radps.front().t_s, 1e-9);  // the streams stay together
  EXPECT_EQ(rep.clock_outliers.at("ACCE"), 1u);
  EXPECT_EQ(rep.clock_outliers.at("GYRO"), 0u);
}
TEST(GetSensorDataBadInput, LandmarkOutsideTheGlobe) {
  expect_import_error("lat", kLogHeader + "POSI;0.15;1;95.0;11.1;0;100\n", 6, "Latitude", "outside");
}

// A real log of the IPIN 2023 competition (Track 3, trial 01, repetition 01).
TEST(GetSensorDataReal, ImportsIpin2023Trial01) {
  MFM_REQUIRE_DATA(log, "ipin2023_track3/logs/IPIN2023_T3_TrainingTrial01_repetition01.txt.gz");
  mfm::io::GetSensorDataReport rep;
  const auto rec = mfm::io::import_getsensordata(log, ipin_origin(), &rep);
  EXPECT_EQ(rec.meta.device.model, "SM-A520F");
  // Counts as in the file (grep -c '^ACCE' etc.).
  EXPECT_EQ(rec.acc_mps2.size(), 11521u);
  EXPECT_EQ(rec.gyro_radps.size(), 23048u);
  EXPECT_EQ(rec.mag_uT.size(), 11522u);
  EXPECT_EQ(rec.orientation.size(), 11521u);
  ASSERT_EQ(rec.landmarks.size(), 14u);
  EXPECT_NEAR(mfm::io::median_rate_hz(mfm::io::times_of(rec.acc_mps2)), 50.0, 0.5);
  EXPECT_NEAR(mfm::io::median_rate_hz(mfm::io::times_of(rec.gyro_radps)), 100.0, 1.0);
  EXPECT_NEAR(mfm::io::median_rate_hz(mfm::io::times_of(rec.mag_uT)), 50.0, 0.5);
  // The sensor clock maps onto the App clock: the first ACCE record (App 0.0542 s, sensor
  // 65093.5471 s) was captured no later than it was read, and not long before (start-up batching).
  EXPECT_LE(rec.acc_mps2.front().t_s, 0.0542);
  EXPECT_GT(rec.acc_mps2.front().t_s, 0.0542 - 0.1);
  EXPECT_NEAR(rep.clock_offset_s.at("ACCE"), 0.0542 - 65093.5471, 0.1);
  // First landmark: POSI;61.4235;1;49.461316433032;11.110964442580;0;100
  double e = 0, n = 0;
  local_en(49.461316433032, 11.110964442580, e, n);
  EXPECT_EQ(rec.landmarks[0].t_s, 61.4235);
  EXPECT_NEAR(rec.landmarks[0].p_n_m.x(), e, 0.005);
  EXPECT_NEAR(rec.landmarks[0].p_n_m.y(), n, 0.005);
  EXPECT_NEAR(rec.landmarks[0].p_n_m.x(), -13.38, 0.01);
  EXPECT_NEAR(rec.landmarks[0].p_n_m.y(), 18.31, 0.01);
  EXPECT_EQ(rec.landmarks[0].floor, 0);
  // Wi-Fi as in the file (grep -c '^WIFI'): 982 readings in 58 scans, one every ~4 s.
  EXPECT_EQ(rec.wifi.size(), 982u);
  EXPECT_NEAR(mfm::io::wifi_scan_rate_hz(rec.wifi), 0.25, 0.01);
  // No gap in the inertial streams of this log.
  EXPECT_LT(rep.max_gap_s.at("GYRO"), 0.05);
}

// Every one of the 36 IPIN 2023 logs imports, writes and reads back; floors match the routes
// (trials 01-05 on floor 0, 21-27 on floor -2) and each phone is one of the two in the data set.
TEST(GetSensorDataReal, AllIpinLogsImportAndReadBack) {
  MFM_REQUIRE_DATA(logs, "ipin2023_track3/logs");
  const fs::path out = mfm::test::scratch_dir("gsd_all");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(logs))
    if (e.path().string().size() > 7 && e.path().string().substr(e.path().string().size() - 7) == ".txt.gz")
      files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 36u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.filename().string());
    const auto rec = mfm::io::import_getsensordata(f, ipin_origin());
    const int trial = std::stoi(f.filename().string().substr(std::string("IPIN2023_T3_TrainingTrial").size(), 2));
    EXPECT_TRUE(rec.meta.device.model == "SM-A520F" || rec.meta.device.model == "SM-G930F") << rec.meta.device.model;
    EXPECT_GT(rec.acc_mps2.size(), 7000u);
    EXPECT_GE(rec.gyro_radps.size(), rec.acc_mps2.size());
    EXPECT_NEAR(mfm::io::median_rate_hz(mfm::io::times_of(rec.mag_uT)), 50.0, 1.0);
    ASSERT_GE(rec.landmarks.size(), 10u);
    for (const auto& l : rec.landmarks) {
      EXPECT_EQ(l.floor, trial <= 5 ? 0 : -2);
      EXPECT_LT(l.p_n_m.norm(), 150.0);  // within the building around the origin
      EXPECT_GT(l.t_s, rec.acc_mps2.front().t_s);
      EXPECT_LT(l.t_s, rec.acc_mps2.back().t_s);
    }
    // Android's magnetometer calibration (accuracy 3) is reached before the first landmark
    // (docs/formats.md); the importer keeps every change of the flag.
    const auto prov = nlohmann::json::parse(rec.meta.provenance_json);
    ASSERT_TRUE(prov.contains("magn_accuracy_changes"));
    double first3 = 1e300;
    for (const auto& c : prov["magn_accuracy_changes"])
      if (c[1].get<int>() == 3) first3 = std::min(first3, c[0].get<double>());
    EXPECT_LT(first3, rec.landmarks.front().t_s);
    const fs::path dir = out / f.filename().string().substr(0, f.filename().string().size() - 7);
    mfm::io::write_recording(rec, dir, false);
    const auto back = mfm::io::read_recording(dir);
    EXPECT_EQ(back.acc_mps2.size(), rec.acc_mps2.size());
    EXPECT_EQ(back.gyro_radps.size(), rec.gyro_radps.size());
    EXPECT_EQ(back.mag_uT.size(), rec.mag_uT.size());
    EXPECT_EQ(back.orientation.size(), rec.orientation.size());
    EXPECT_EQ(back.landmarks.size(), rec.landmarks.size());
    EXPECT_EQ(back.mag_uT.back().v, rec.mag_uT.back().v);
    EXPECT_GT(rec.wifi.size(), 300u);
    ASSERT_EQ(back.wifi.size(), rec.wifi.size());
    EXPECT_EQ(back.wifi.back().bssid, rec.wifi.back().bssid);
    EXPECT_EQ(back.wifi.back().rss_dBm, rec.wifi.back().rss_dBm);
    fs::remove_all(dir);
  }
}

}  // namespace
