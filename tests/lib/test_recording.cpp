// Recording directories: exact round trip, validation of meta.json, atomic writing.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "mfm/io/error.hpp"
#include "mfm/io/recording.hpp"
#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using mfm::io::InputError;

mfm::io::Recording sample_recording() {
  mfm::io::Recording r;
  r.meta.device = {"acme", "Phone 1", 33};
  r.meta.origin = mfm::io::GeodeticOrigin{49.46115181, 11.11114911, 310.5};
  r.meta.building = "100";
  r.meta.provenance_json = R"({"source":"unit test","n":3})";
  for (int i = 0; i < 5; ++i) {
    const double t = 0.1 + 0.02 * i;
    r.acc_mps2.push_back({t, {0.1 * i, 9.8, 1.0 / 3.0}});
    r.gyro_radps.push_back({t + 0.001, {1e-3, -2e-3 * i, 0.3}});
    r.gyro_radps.push_back({t + 0.011, {1e-3, -2e-3 * i, 0.31}});
    r.mag_uT.push_back({t, {-2.1, -34.14 + i, -45.42}});
    r.foot_imu.push_back({t, {0, 0, 9.81}, {0.1, 0.2, 0.3}});
    r.orientation.push_back({t, Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()))});
    r.reference_poses.push_back({t, {1.0 * i, 2.0, 1.4}, Eigen::Quaterniond(0.5, 0.5, 0.5, 0.5)});
    r.truth.push_back({t, {1.0 * i, 2.0, 1.4}, Eigen::Quaterniond(0.5, -0.5, 0.5, 0.5)});
    r.truth_field_n_uT.push_back({t, {1.5, 20.25 + i, -43.0}});
    r.truth_foot.push_back({t, {0.5 * i, 2.1, 0.06}, Eigen::Quaterniond::Identity()});
  }
  r.landmarks.push_back({0.15, {-13.387, 18.309}, -2});
  // Two Wi-Fi scans: readings of one scan share its time.
  r.wifi.push_back({0.11, 0x202300000001ULL, 2437, -60});
  r.wifi.push_back({0.11, 0xa0b1c2d3e4f5ULL, 5180, -71.5});
  r.wifi.push_back({4.11, 0x202300000001ULL, 2437, -58});
  return r;
}

template <class A>
void expect_same_times(const std::vector<A>& a, const std::vector<A>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].t_s, b[i].t_s);
}

TEST(Recording, WriteReadRoundTripIsExact) {
  const fs::path dir = mfm::test::scratch_dir("rec_roundtrip") / "rec";
  const auto r = sample_recording();
  mfm::io::write_recording(r, dir, false);
  const auto b = mfm::io::read_recording(dir);
  EXPECT_EQ(b.meta.device.model, "Phone 1");
  EXPECT_EQ(b.meta.device.android_api, 33);
  ASSERT_TRUE(b.meta.origin.has_value());
  EXPECT_EQ(b.meta.origin->lat_deg, 49.46115181);
  EXPECT_EQ(b.meta.origin->height_m, 310.5);
  EXPECT_EQ(b.meta.building, "100");
  EXPECT_EQ(nlohmann::json::parse(b.meta.provenance_json), nlohmann::json::parse(r.meta.provenance_json));
  expect_same_times(r.acc_mps2, b.acc_mps2);
  expect_same_times(r.gyro_radps, b.gyro_radps);
  expect_same_times(r.foot_imu, b.foot_imu);
  expect_same_times(r.truth, b.truth);
  expect_same_times(r.truth_field_n_uT, b.truth_field_n_uT);
  expect_same_times(r.truth_foot, b.truth_foot);
  for (std::size_t i = 0; i < r.truth_field_n_uT.size(); ++i) EXPECT_EQ(r.truth_field_n_uT[i].v, b.truth_field_n_uT[i].v);
  for (std::size_t i = 0; i < r.acc_mps2.size(); ++i) EXPECT_EQ(r.acc_mps2[i].v, b.acc_mps2[i].v);
  for (std::size_t i = 0; i < r.mag_uT.size(); ++i) EXPECT_EQ(r.mag_uT[i].v, b.mag_uT[i].v);
  for (std::size_t i = 0; i < r.foot_imu.size(); ++i) EXPECT_EQ(r.foot_imu[i].gyro_radps, b.foot_imu[i].gyro_radps);
  for (std::size_t i = 0; i < r.truth.size(); ++i) {
    EXPECT_EQ(r.truth[i].p_n_m, b.truth[i].p_n_m);
    EXPECT_NEAR(r.truth[i].q_b_n.angularDistance(b.truth[i].q_b_n), 0.0, 1e-12);
  }
  ASSERT_EQ(b.landmarks.size(), 1u);
  EXPECT_EQ(b.landmarks[0].floor, -2);
  EXPECT_EQ(b.landmarks[0].p_n_m, r.landmarks[0].p_n_m);
  expect_same_times(r.wifi, b.wifi);
  for (std::size_t i = 0; i < r.wifi.size(); ++i) {
    EXPECT_EQ(r.wifi[i].bssid, b.wifi[i].bssid);
    EXPECT_EQ(r.wifi[i].freq_MHz, b.wifi[i].freq_MHz);
    EXPECT_EQ(r.wifi[i].rss_dBm, b.wifi[i].rss_dBm);
  }
  // The metadata records the sampling rates.
  const auto meta = nlohmann::json::parse(std::ifstream(dir / "meta.json"));
  EXPECT_NEAR(meta["streams"]["acc"]["rate_hz"].get<double>(), 50.0, 1e-6);
  EXPECT_NEAR(meta["streams"]["gyro"]["rate_hz"].get<double>(), 100.0, 1e-6);
  EXPECT_NEAR(meta["streams"]["wifi"]["rate_hz"].get<double>(), 0.25, 1e-9);  // scans, not readings
  std::ifstream wifi(dir / "wifi.csv");
  std::string header, row;
  std::getline(wifi, header);
  std::getline(wifi, row);
  std::getline(wifi, row);
  EXPECT_EQ(header, "t_s,bssid,freq_MHz,rss_dBm");
  EXPECT_EQ(row, "0.11,a0:b1:c2:d3:e4:f5,5180,-71.5");
}

TEST(Recording, OptionalStreamsMayBeAbsent) {
  const fs::path dir = mfm::test::scratch_dir("rec_minimal") / "rec";
  auto r = sample_recording();
  r.foot_imu.clear();
  r.orientation.clear();
  r.landmarks.clear();
  r.reference_poses.clear();
  r.truth.clear();
  r.truth_field_n_uT.clear();
  r.truth_foot.clear();
  r.wifi.clear();
  r.meta.origin.reset();
  mfm::io::write_recording(r, dir, false);
  EXPECT_FALSE(fs::exists(dir / "truth.csv"));
  EXPECT_FALSE(fs::exists(dir / "wifi.csv"));
  const auto b = mfm::io::read_recording(dir);
  EXPECT_FALSE(b.meta.origin.has_value());
  EXPECT_TRUE(b.truth.empty());
  EXPECT_EQ(b.acc_mps2.size(), 5u);
}

TEST(Recording, RefusesToOverwriteAndReplacesWithForce) {
  const fs::path dir = mfm::test::scratch_dir("rec_overwrite") / "rec";
  auto r = sample_recording();
  mfm::io::write_recording(r, dir, false);
  r.meta.device.model = "Phone 2";
  EXPECT_THROW(mfm::io::write_recording(r, dir, false), std::runtime_error);
  EXPECT_EQ(mfm::io::read_recording(dir).meta.device.model, "Phone 1");  // untouched
  mfm::io::write_recording(r, dir, true);
  EXPECT_EQ(mfm::io::read_recording(dir).meta.device.model, "Phone 2");
}

TEST(Recording, FailedWriteLeavesNothingBehind) {
  const fs::path parent = mfm::test::scratch_dir("rec_failed");
  auto r = sample_recording();
  r.mag_uT.clear();  // a required stream
  EXPECT_THROW(mfm::io::write_recording(r, parent / "rec", false), InputError);
  EXPECT_TRUE(fs::is_empty(parent)) << "no partial output, no temporary directory";
  r = sample_recording();
  r.acc_mps2[3].t_s = r.acc_mps2[2].t_s;  // time must increase
  EXPECT_THROW(mfm::io::write_recording(r, parent / "rec", false), InputError);
  EXPECT_TRUE(fs::is_empty(parent));
}

// Writes the sample recording, lets `edit` corrupt it, and expects read_recording to name `file`
// and `field` with a message containing `what`.
template <class Edit>
void expect_read_error(const std::string& name, Edit edit, const std::string& file, const std::string& field,
                       const std::string& what) {
  const fs::path dir = mfm::test::scratch_dir("rec_bad_" + name) / "rec";
  mfm::io::write_recording(sample_recording(), dir, false);
  edit(dir);
  try {
    mfm::io::read_recording(dir);
    FAIL() << "accepted a bad recording: " << name;
  } catch (const InputError& e) {
    EXPECT_EQ(fs::path(e.file()).filename().string(), file) << e.what();
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(e.message().find(what), std::string::npos) << e.what();
  }
}

void edit_meta(const fs::path& dir, const std::function<void(nlohmann::json&)>& f) {
  auto j = nlohmann::json::parse(std::ifstream(dir / "meta.json"));
  f(j);
  std::ofstream(dir / "meta.json") << j.dump(2) << "\n";
}

TEST(RecordingBadInput, MissingMeta) {
  expect_read_error("nometa", [](const fs::path& d) { fs::remove(d / "meta.json"); }, "meta.json", "", "missing");
}
TEST(RecordingBadInput, MetaNotJson) {
  expect_read_error("notjson", [](const fs::path& d) { std::ofstream(d / "meta.json") << "{\"format\": \n"; },
                    "meta.json", "", "not valid JSON");
  expect_read_error("deep",
                    [](const fs::path& d) {
                      std::ofstream(d / "meta.json") << "{\"provenance\": " << std::string(100000, '[') << std::string(100000, ']') << "}";
                    },
                    "meta.json", "", "nested deeper than 32 levels");
}
TEST(RecordingBadInput, ForeignFormat) {
  expect_read_error("foreign", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["format"] = "geojson"; }); },
                    "meta.json", "format", "not an mfm recording");
}
TEST(RecordingBadInput, NewerVersion) {
  expect_read_error("version", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["format_version"] = 2; }); },
                    "meta.json", "format_version", "not supported");
}
TEST(RecordingBadInput, UnknownKey) {
  expect_read_error("key", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["orign"] = 1; }); }, "meta.json",
                    "orign", "unknown key");
}
TEST(RecordingBadInput, UnsupportedFrame) {
  expect_read_error("frame", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["frames"]["navigation"] = "NED"; }); },
                    "meta.json", "frames.navigation", "unsupported frame");
}
TEST(RecordingBadInput, BadOriginType) {
  expect_read_error("origin", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["origin"]["lat_deg"] = "49"; }); },
                    "meta.json", "origin.lat_deg", "expected a number");
}
TEST(RecordingBadInput, ListedStreamMissing) {
  expect_read_error("nofile", [](const fs::path& d) { fs::remove(d / "truth.csv"); }, "truth.csv", "",
                    "listed in meta.json");
}
TEST(RecordingBadInput, UnlistedStreamPresent) {
  expect_read_error("unlisted", [](const fs::path& d) { edit_meta(d, [](auto& j) { j["streams"].erase("truth"); }); },
                    "meta.json", "streams.truth", "not listed");
}
TEST(RecordingBadInput, BadStreamFile) {
  expect_read_error("csv", [](const fs::path& d) { std::ofstream(d / "gyro.csv") << "t_s,wx_radps,wy_radps,wz_radps\n1,2,3\n"; },
                    "gyro.csv", "wz_radps", "missing field");
}
TEST(RecordingBadInput, QuaternionNotUnit) {
  expect_read_error("quat", [](const fs::path& d) { std::ofstream(d / "orientation.csv") << "t_s,qw,qx,qy,qz\n1,1,0.5,0,0\n"; },
                    "orientation.csv", "qw", "quaternion norm");
}
TEST(RecordingBadInput, DimensionlessColumnGivenAUnit) {
  expect_read_error("qunit", [](const fs::path& d) { std::ofstream(d / "orientation.csv") << "t_s,qw_rad,qx,qy,qz\n1,1,0,0,0\n"; },
                    "orientation.csv", "qw_rad", "unknown unit");
}
TEST(RecordingBadInput, FractionalFloor) {
  expect_read_error("floor", [](const fs::path& d) { std::ofstream(d / "landmarks.csv") << "t_s,x_m,y_m,floor\n1,2,3,0.5\n"; },
                    "landmarks.csv", "floor", "integer");
}
TEST(RecordingBadInput, WifiStream) {
  const auto wifi = [](const std::string& text) {
    return [text](const fs::path& d) { std::ofstream(d / "wifi.csv") << text; };
  };
  expect_read_error("wifi_header", wifi("t_s,bssid,rss_dBm\n1,20:23:00:00:00:01,-60\n"), "wifi.csv", "",
                    "expected the header");
  expect_read_error("wifi_mac", wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:01,2437,-60\n"), "wifi.csv", "bssid",
                    "six hex pairs");
  expect_read_error("wifi_rss", wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:00:01,2437,nan\n"), "wifi.csv",
                    "rss_dBm", "finite");
  expect_read_error("wifi_freq", wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:00:01,0,-60\n"), "wifi.csv",
                    "freq_MHz", "outside");
  expect_read_error("wifi_back",
                    wifi("t_s,bssid,freq_MHz,rss_dBm\n2,20:23:00:00:00:01,2437,-60\n1,20:23:00:00:00:02,2437,-60\n"),
                    "wifi.csv", "t_s", "backwards");
  expect_read_error("wifi_twice",
                    wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:00:01,2437,-60\n1,20:23:00:00:00:01,2437,-61\n"),
                    "wifi.csv", "bssid", "heard twice");
  expect_read_error("wifi_trunc", wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:00:01,2437,-60"), "wifi.csv", "",
                    "truncated");
  expect_read_error("wifi_fields", wifi("t_s,bssid,freq_MHz,rss_dBm\n1,20:23:00:00:00:01,2437,-60,3\n"), "wifi.csv",
                    "", "more than 4");
}

}  // namespace
