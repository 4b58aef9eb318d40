// The owning magnetic map and its file: exact round trip, gzip, overwrite refusal, and every kind of
// bad file rejected with an InputError naming the JSON path of the field.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "test_data.hpp"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using mfm::io::InputError;
using mfm::map::MagneticMap;

mfm::GridGeometryd small_geometry() {
  mfm::GridGeometryd g;
  g.x0_m = -13.35;
  g.y0_m = 2.0 / 3.0;
  g.cell_m = 0.3;
  g.nx = 4;
  g.ny = 3;
  return g;
}

// 4 x 3 cells; cell (1, 1) (linear index 5) is invalid, cell (2, 0) (index 2) is filled (0 samples),
// the others hold samples. Numbers chosen to need all 17 digits, or none.
MagneticMap sample_map() {
  MagneticMap m(small_geometry());
  for (int iy = 0; iy < 3; ++iy)
    for (int ix = 0; ix < 4; ++ix)
      m.set_cell(ix, iy, Eigen::Vector3d(1.0 / 3.0 + ix, -34.14 + 0.1 * iy, -45.42 - 1e-9 * ix), 3 + ix + iy,
                 0.125 * ix + 1.0 / 7.0);
  m.clear_cell(1, 1);
  m.set_cell(2, 0, Eigen::Vector3d(-0.0, 1e-300, 123456.789e10));
  m.set_cell(3, 2, Eigen::Vector3d(2, 3, 4), 1, 0.0);
  m.meta.floor = -2;
  m.meta.origin = mfm::io::GeodeticOrigin{49.46115181, 11.11114911, 310.5};
  m.meta.building = "100";
  m.meta.creation.interpolation_radius_m = 1.0;
  m.meta.biases.push_back({"survey01", Eigen::Vector3d(12.5, -3.0 / 7.0, 40.0)});
  m.meta.biases.push_back({"survey02", Eigen::Vector3d(-1, 0, 1e-7)});
  m.meta.provenance_json = R"({"tool":"unit test","inputs":["a","b"],"n":3})";
  // Two Wi-Fi fingerprints over three access points.
  m.meta.wifi.access_points = {0x202300000001ULL, 0xa0b1c2d3e4f5ULL, 0x202300000015ULL};
  m.meta.wifi.fingerprints.push_back({Eigen::Vector2d(-12.5, 1.0 / 3.0), {{0, -60.0}, {2, -71.5}}});
  m.meta.wifi.fingerprints.push_back({Eigen::Vector2d(-12.2, 1.5), {{0, -65.0}, {1, -80.0}, {2, -90.25}}});
  return m;
}

void expect_same_map(const MagneticMap& a, const MagneticMap& b) {
  const auto& ga = a.geometry();
  const auto& gb = b.geometry();
  EXPECT_EQ(ga.x0_m, gb.x0_m);
  EXPECT_EQ(ga.y0_m, gb.y0_m);
  EXPECT_EQ(ga.cell_m, gb.cell_m);
  ASSERT_EQ(ga.nx, gb.nx);
  ASSERT_EQ(ga.ny, gb.ny);
  for (int iy = 0; iy < ga.ny; ++iy) {
    for (int ix = 0; ix < ga.nx; ++ix) {
      ASSERT_EQ(a.valid(ix, iy), b.valid(ix, iy)) << ix << "," << iy;
      if (a.valid(ix, iy)) {
        EXPECT_EQ(a.field_n_uT(ix, iy), b.field_n_uT(ix, iy)) << ix << "," << iy;
        // -0.0 == 0.0 compares equal; the sign must survive too.
        for (int k = 0; k < 3; ++k)
          EXPECT_EQ(std::signbit(a.field_n_uT(ix, iy)[k]), std::signbit(b.field_n_uT(ix, iy)[k]));
      }
      EXPECT_EQ(a.sample_count(ix, iy), b.sample_count(ix, iy));
      EXPECT_EQ(a.spread_uT(ix, iy), b.spread_uT(ix, iy));
    }
  }
  EXPECT_EQ(a.meta.floor, b.meta.floor);
  ASSERT_EQ(a.meta.origin.has_value(), b.meta.origin.has_value());
  if (a.meta.origin) {
    EXPECT_EQ(a.meta.origin->lat_deg, b.meta.origin->lat_deg);
    EXPECT_EQ(a.meta.origin->lon_deg, b.meta.origin->lon_deg);
    EXPECT_EQ(a.meta.origin->height_m, b.meta.origin->height_m);
  }
  EXPECT_EQ(a.meta.building, b.meta.building);
  EXPECT_EQ(a.meta.creation.interpolation_radius_m, b.meta.creation.interpolation_radius_m);
  EXPECT_EQ(a.meta.wifi.access_points, b.meta.wifi.access_points);
  ASSERT_EQ(a.meta.wifi.fingerprints.size(), b.meta.wifi.fingerprints.size());
  for (std::size_t i = 0; i < a.meta.wifi.fingerprints.size(); ++i) {
    EXPECT_EQ(a.meta.wifi.fingerprints[i].p_n_m, b.meta.wifi.fingerprints[i].p_n_m);
    EXPECT_EQ(a.meta.wifi.fingerprints[i].rss_dBm, b.meta.wifi.fingerprints[i].rss_dBm);
  }
  ASSERT_EQ(a.meta.biases.size(), b.meta.biases.size());
  for (std::size_t i = 0; i < a.meta.biases.size(); ++i) {
    EXPECT_EQ(a.meta.biases[i].recording, b.meta.biases[i].recording);
    EXPECT_EQ(a.meta.biases[i].bias_b_uT, b.meta.biases[i].bias_b_uT);
  }
  EXPECT_EQ(json::parse(a.meta.provenance_json), json::parse(b.meta.provenance_json));
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

TEST(MagneticMap, CellsAndView) {
  MagneticMap m(small_geometry());
  EXPECT_EQ(m.cell_count(), 12);
  EXPECT_EQ(m.valid_cell_count(), 0);
  EXPECT_FALSE(m.valid(3, 2));
  m.set_cell(1, 2, Eigen::Vector3d(1, 2, 3), 4, 0.5);
  m.set_cell(2, 2, Eigen::Vector3d(4, 5, 6));  // filled: no samples, no spread
  EXPECT_EQ(m.valid_cell_count(), 2);
  EXPECT_EQ(m.field_n_uT(1, 2), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(m.sample_count(1, 2), 4);
  EXPECT_EQ(m.spread_uT(1, 2), 0.5);
  EXPECT_EQ(m.sample_count(2, 2), 0);
  EXPECT_FALSE(m.spread_uT(2, 2).has_value());
  // The core view sees the same cells.
  Eigen::Vector3d B;
  ASSERT_EQ(m.view().lookup(m.geometry().cell_centre_m(1, 2), &B), mfm::MapLookupStatus::Ok);
  EXPECT_EQ(B, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(m.view().lookup(m.geometry().cell_centre_m(1, 1), &B), mfm::MapLookupStatus::InvalidCell);
  m.clear_cell(1, 2);
  EXPECT_FALSE(m.valid(1, 2));
  EXPECT_EQ(m.sample_count(1, 2), 0);
  // Misuse is an exception, not a silent error.
  EXPECT_THROW(m.valid(4, 0), std::out_of_range);
  EXPECT_THROW(m.field_n_uT(0, -1), std::out_of_range);
  EXPECT_THROW(m.field_n_uT(1, 2), std::logic_error);
  EXPECT_THROW(m.set_cell(0, 0, Eigen::Vector3d(std::nan(""), 0, 0)), std::invalid_argument);
  EXPECT_THROW(m.set_cell(0, 0, Eigen::Vector3d::Zero(), -1), std::invalid_argument);
  EXPECT_THROW(m.set_cell(0, 0, Eigen::Vector3d::Zero(), 2, -0.1), std::invalid_argument);
  mfm::GridGeometryd bad = small_geometry();
  bad.cell_m = 0;
  EXPECT_THROW(MagneticMap{bad}, std::invalid_argument);
}

TEST(MapFile, WriteReadRoundTripIsExact) {
  const fs::path dir = mfm::test::scratch_dir("map_roundtrip");
  const MagneticMap m = sample_map();
  mfm::map::write_map(m, dir / "floor.map.json", false);
  const MagneticMap b = mfm::map::read_map(dir / "floor.map.json");
  expect_same_map(m, b);
  EXPECT_EQ(b.valid_cell_count(), 11);
  // Writing what was read gives the same text, byte for byte.
  EXPECT_EQ(mfm::map::format_map(b), mfm::map::format_map(m));
  // A map without origin, biases or interpolation.
  MagneticMap plain = mfm::map::sample_map_from_field(small_geometry(), [](const Eigen::Vector2d& p) {
    return Eigen::Vector3d(p.x(), p.y(), -40.0);
  });
  mfm::map::write_map(plain, dir / "plain.json", false);
  expect_same_map(plain, mfm::map::read_map(dir / "plain.json"));
}

TEST(MapFile, FileIsSelfDescribing) {
  const json j = json::parse(mfm::map::format_map(sample_map()));
  EXPECT_EQ(j["format"], "mfm-map");
  EXPECT_EQ(j["format_version"], mfm::map::kMapFormatVersion);
  EXPECT_EQ(j["frames"]["navigation"], "ENU");
  EXPECT_EQ(j["grid"]["nx"], 4);
  EXPECT_EQ(j["floor"], -2);
  // Layers are row-major (iy * nx + ix); the invalid cell (1, 1) is index 5.
  EXPECT_TRUE(j["layers"]["bx_uT"][5].is_null());
  EXPECT_TRUE(j["layers"]["spread_uT"][5].is_null());
  EXPECT_EQ(j["layers"]["count"][5], 0);
  EXPECT_EQ(j["layers"]["bx_uT"][1 * 4 + 2].get<double>(), 1.0 / 3.0 + 2);
  EXPECT_EQ(j["layers"]["by_uT"][2 * 4 + 0].get<double>(), -34.14 + 0.1 * 2);
  EXPECT_TRUE(j["layers"]["spread_uT"][2].is_null());  // filled cell: no samples
  EXPECT_EQ(j["biases"][1]["recording"], "survey02");
}

TEST(MapFile, ReadsGzip) {
  const fs::path dir = mfm::test::scratch_dir("map_gzip");
  const MagneticMap m = sample_map();
  const std::string text = mfm::map::format_map(m);
  const fs::path path = dir / "floor.json";  // the name says nothing: detected by content
  gzFile f = gzopen(path.string().c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(f);
  expect_same_map(m, mfm::map::read_map(path));
}

TEST(MapFile, RefusesToOverwriteAndReplacesWhenAsked) {
  const fs::path dir = mfm::test::scratch_dir("map_overwrite");
  const fs::path path = dir / "floor.json";
  MagneticMap m = sample_map();
  mfm::map::write_map(m, path, false);
  m.meta.building = "other";
  EXPECT_THROW(mfm::map::write_map(m, path, false), std::runtime_error);
  EXPECT_EQ(mfm::map::read_map(path).meta.building, "100");  // untouched
  mfm::map::write_map(m, path, true);
  EXPECT_EQ(mfm::map::read_map(path).meta.building, "other");
  // No temporary files are left beside it.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

// A header asking for far more cells than the file holds is refused before the grid is allocated:
// 20 000 x 20 000 cells (about 15 GB, which the reader used to allocate first) under a 1 GiB
// address-space limit.
#if defined(__SANITIZE_ADDRESS__)  // GCC's
#define MFM_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)  // clang's
#define MFM_TEST_UNDER_ASAN 1
#endif
#endif
TEST(MapFile, AHeaderAskingForBillionsOfCellsAllocatesNothing) {
#if defined(MFM_TEST_UNDER_ASAN)
  GTEST_SKIP() << "an address-space limit does not mix with AddressSanitizer's shadow memory";
#endif
  const fs::path dir = mfm::test::scratch_dir("map_huge_header");
  json j = json::parse(mfm::map::format_map(sample_map()));
  j["grid"]["nx"] = 20000;
  j["grid"]["ny"] = 20000;
  const fs::path path = dir / "huge.json";
  mfm::io::write_file_atomic(path, j.dump());
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        rlimit limit;
        limit.rlim_cur = limit.rlim_max = 1ul << 30;
        setrlimit(RLIMIT_AS, &limit);
        int code = 5;
        try {
          (void)mfm::map::read_map(path);
        } catch (const mfm::io::InputError& e) {
          code = std::string(e.what()).find("layers.bx_uT") != std::string::npos ? 0 : 3;
        } catch (...) {
          code = 4;  // std::bad_alloc: it allocated first
        }
        std::_Exit(code);
      },
      testing::ExitedWithCode(0), "");
}

TEST(MapFile, WriterRejectsUnwritableMetadataAndWritesNothing) {
  const fs::path dir = mfm::test::scratch_dir("map_bad_meta");
  MagneticMap m = sample_map();
  m.meta.provenance_json = "[1, 2]";
  EXPECT_THROW(mfm::map::write_map(m, dir / "a.json", false), std::invalid_argument);
  m = sample_map();
  m.meta.provenance_json = "{oops";
  EXPECT_THROW(mfm::map::write_map(m, dir / "a.json", false), std::invalid_argument);
  m = sample_map();
  m.meta.biases[0].bias_b_uT.x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(mfm::map::write_map(m, dir / "a.json", false), std::invalid_argument);
  m = sample_map();
  m.meta.creation.interpolation_radius_m = -1;
  EXPECT_THROW(mfm::map::write_map(m, dir / "a.json", false), std::invalid_argument);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(MapFile, SampleMapFromFieldMarksNonFiniteCellsInvalid) {
  const auto g = small_geometry();
  const MagneticMap m = mfm::map::sample_map_from_field(g, [&](const Eigen::Vector2d& p) {
    if (p.x() > g.x0_m + 2.5 * g.cell_m) return Eigen::Vector3d(std::nan(""), 0, 0);  // column 3: outside
    return Eigen::Vector3d(p.x(), 2 * p.y(), -45.0);
  });
  EXPECT_EQ(m.valid_cell_count(), 9);
  EXPECT_FALSE(m.valid(3, 1));
  EXPECT_EQ(m.field_n_uT(2, 1), Eigen::Vector3d(g.cell_centre_m(2, 1).x(), 2 * g.cell_centre_m(2, 1).y(), -45.0));
  EXPECT_EQ(m.sample_count(2, 1), 0);
  EXPECT_FALSE(m.spread_uT(2, 1).has_value());
  EXPECT_THROW(mfm::map::sample_map_from_field(g, nullptr), std::invalid_argument);
}

// --- bad files -------------------------------------------------------------------------------

struct BadCase {
  const char* name;
  std::function<void(json&)> edit;  // applied to the sample map's JSON
  std::string field;                // expected InputError field
  std::string message_part;         // expected in the message
};

void expect_rejected(const fs::path& path, const std::string& field, const std::string& message_part,
                     const std::string& name) {
  try {
    mfm::map::read_map(path);
    ADD_FAILURE() << name << ": accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path.string()) << name;
    EXPECT_EQ(e.line(), 0u) << name;
    EXPECT_EQ(e.field(), field) << name << ": " << e.what();
    EXPECT_NE(e.message().find(message_part), std::string::npos) << name << ": " << e.what();
  }
}

TEST(MapFile, EveryBadFileIsAnInputErrorNamingTheField) {
  const fs::path dir = mfm::test::scratch_dir("map_bad");
  const json good = json::parse(mfm::map::format_map(sample_map()));
  const std::vector<BadCase> cases = {
      // identification
      {"foreign format", [](json& j) { j["format"] = "mfm-recording"; }, "format", "not an mfm map"},
      {"no format", [](json& j) { j.erase("format"); }, "format", "not an mfm map"},
      {"future version", [](json& j) { j["format_version"] = 2; }, "format_version", "not supported"},
      {"version as text", [](json& j) { j["format_version"] = "1"; }, "format_version", "integer"},
      // missing and unknown keys
      {"missing grid", [](json& j) { j.erase("grid"); }, "grid", "missing"},
      {"missing layer", [](json& j) { j["layers"].erase("count"); }, "layers.count", "missing"},
      {"missing nx", [](json& j) { j["grid"].erase("nx"); }, "grid.nx", "missing"},
      {"missing bias vector", [](json& j) { j["biases"][1].erase("bias_b_uT"); }, "biases[1].bias_b_uT", "missing"},
      {"unknown top-level key", [](json& j) { j["colour"] = 1; }, "colour", "unknown key"},
      {"unknown grid key", [](json& j) { j["grid"]["dx"] = 1; }, "grid.dx", "unknown key"},
      {"unknown layer", [](json& j) { j["layers"]["bw_uT"] = j["layers"]["bx_uT"]; }, "layers.bw_uT", "unknown key"},
      {"unknown origin key", [](json& j) { j["origin"]["alt"] = 1; }, "origin.alt", "unknown key"},
      {"unknown frames key", [](json& j) { j["frames"]["body"] = "x"; }, "frames.body", "unknown key"},
      // wrong types and values
      {"fractional nx", [](json& j) { j["grid"]["nx"] = 3.5; }, "grid.nx", "integer"},
      {"x0 as text", [](json& j) { j["grid"]["x0_m"] = "0"; }, "grid.x0_m", "number"},
      {"layer not an array", [](json& j) { j["layers"]["bx_uT"] = json::object(); }, "layers.bx_uT", "array"},
      {"value as text", [](json& j) { j["layers"]["by_uT"][1] = "a"; }, "layers.by_uT[1]", "number"},
      // (the layers are read outside the tree: an element that is an array, an object or a
      // boolean is one element, and the ones after it keep their indices)
      {"value as an array", [](json& j) { j["layers"]["by_uT"][1] = json::array({1.0, json::array({2.0})}); },
       "layers.by_uT[1]", "expected a number"},
      {"value as an object", [](json& j) { j["layers"]["bx_uT"][0] = json{{"a", json::array({1})}}; },
       "layers.bx_uT[0]", "expected a number"},
      {"count as a boolean", [](json& j) { j["layers"]["count"][0] = true; }, "layers.count[0]", "expected an integer"},
      {"huge count", [](json& j) { j["layers"]["count"][0] = ~std::uint64_t(0); }, "layers.count[0]", "integer in [0,"},
      {"a nested array shifts nothing", [](json& j) { j["layers"]["bz_uT"][4] = json::array({1.0, 2.0}); },
       "layers.bz_uT[4]", "expected a number"},
      {"building as number", [](json& j) { j["building"] = 3; }, "building", "string"},
      {"fractional floor", [](json& j) { j["floor"] = 1.5; }, "floor", "integer"},
      {"biases not an array", [](json& j) { j["biases"] = json::object(); }, "biases", "array"},
      {"short bias", [](json& j) { j["biases"][0]["bias_b_uT"].erase(2); }, "biases[0].bias_b_uT", "3 numbers"},
      {"bias as text", [](json& j) { j["biases"][0]["bias_b_uT"][2] = "x"; }, "biases[0].bias_b_uT[2]", "number"},
      {"provenance not an object", [](json& j) { j["provenance"] = "x"; }, "provenance", "object"},
      {"origin a number", [](json& j) { j["origin"] = 5; }, "origin", "object or null"},
      {"latitude off the globe", [](json& j) { j["origin"]["lat_deg"] = 91.0; }, "origin.lat_deg", "latitude"},
      {"other frame", [](json& j) { j["frames"]["navigation"] = "NED"; }, "frames.navigation", "ENU"},
      {"negative radius", [](json& j) { j["creation"]["interpolation_radius_m"] = -1; },
       "creation.interpolation_radius_m", ">= 0"},
      // sizes
      {"zero cell size", [](json& j) { j["grid"]["cell_m"] = 0; }, "grid.cell_m", "positive"},
      {"negative cell size", [](json& j) { j["grid"]["cell_m"] = -0.3; }, "grid.cell_m", "positive"},
      {"zero nx", [](json& j) { j["grid"]["nx"] = 0; }, "grid.nx", "integer in [1,"},
      {"negative ny", [](json& j) { j["grid"]["ny"] = -3; }, "grid.ny", "integer in [1,"},
      {"huge grid", [](json& j) { j["grid"]["nx"] = 100000; j["grid"]["ny"] = 100000; }, "grid", "too many"},
      {"long layer", [](json& j) { j["layers"]["bz_uT"].push_back(1.0); }, "layers.bz_uT", "expected nx * ny = 12"},
      {"short layer", [](json& j) { j["layers"]["spread_uT"].erase(0); }, "layers.spread_uT", "has 11 entries"},
      {"layers for another grid", [](json& j) { j["grid"]["nx"] = 3; }, "layers.bx_uT", "expected nx * ny = 9"},
      // cell consistency: cell 5 is invalid, cell 2 is filled (no samples), cell 0 has samples
      {"value in an invalid cell", [](json& j) { j["layers"]["by_uT"][5] = 1.0; }, "layers.by_uT[5]", "invalid cell"},
      {"valid cell without a value", [](json& j) { j["layers"]["bz_uT"][0] = nullptr; }, "layers.bz_uT[0]",
       "null in a valid cell"},
      {"samples in an invalid cell", [](json& j) { j["layers"]["count"][5] = 2; }, "layers.count[5]", "invalid cell"},
      {"negative count", [](json& j) { j["layers"]["count"][0] = -1; }, "layers.count[0]", "integer in [0,"},
      {"fractional count", [](json& j) { j["layers"]["count"][0] = 1.5; }, "layers.count[0]", "integer"},
      {"spread without samples", [](json& j) { j["layers"]["spread_uT"][2] = 0.5; }, "layers.spread_uT[2]", "null"},
      {"samples without spread", [](json& j) { j["layers"]["spread_uT"][0] = nullptr; }, "layers.spread_uT[0]",
       "missing"},
      {"negative spread", [](json& j) { j["layers"]["spread_uT"][0] = -0.5; }, "layers.spread_uT[0]", ">= 0"},
      // Wi-Fi fingerprints
      {"unknown wifi key", [](json& j) { j["wifi"]["ssids"] = 1; }, "wifi.ssids", "unknown key"},
      {"missing fingerprints", [](json& j) { j["wifi"].erase("fingerprints"); }, "wifi.fingerprints", "missing"},
      {"malformed BSSID", [](json& j) { j["wifi"]["access_points"][1] = "a0:b1:c2"; }, "wifi.access_points[1]",
       "six hex pairs"},
      {"BSSID twice", [](json& j) { j["wifi"]["access_points"][1] = "20:23:00:00:00:01"; }, "wifi.access_points[1]",
       "twice"},
      {"access point out of range", [](json& j) { j["wifi"]["fingerprints"][1]["rss_dBm"][2][0] = 3; },
       "wifi.fingerprints[1].rss_dBm[2][0]", "integer in [0, 2]"},
      {"access points out of order", [](json& j) { j["wifi"]["fingerprints"][1]["rss_dBm"][1][0] = 0; },
       "wifi.fingerprints[1].rss_dBm[1][0]", "increase"},
      {"RSS off the scale", [](json& j) { j["wifi"]["fingerprints"][0]["rss_dBm"][0][1] = -400; },
       "wifi.fingerprints[0].rss_dBm[0][1]", "outside"},
      {"fingerprint without position", [](json& j) { j["wifi"]["fingerprints"][0].erase("x_m"); },
       "wifi.fingerprints[0].x_m", "missing"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    json j = good;
    cases[i].edit(j);
    const fs::path path = dir / ("bad" + std::to_string(i) + ".json");
    write_text(path, j.dump(1));
    expect_rejected(path, cases[i].field, cases[i].message_part, cases[i].name);
  }
}

TEST(MapFile, BadJsonTextIsAnInputErrorAtItsField) {
  const fs::path dir = mfm::test::scratch_dir("map_bad_text");
  const std::string good = mfm::map::format_map(sample_map());
  // Not JSON at all, and not an object.
  write_text(dir / "garbage.json", "{ not json");
  expect_rejected(dir / "garbage.json", "", "not valid JSON", "garbage");
  write_text(dir / "array.json", "[1, 2]");
  expect_rejected(dir / "array.json", "", "JSON object", "array");
  // Nesting deeper than any map needs (a hostile file): refused at its path, the parser's own
  // message without nlohmann's "[json.exception...]" prefix.
  write_text(dir / "deep.json", "{\"building\": " + std::string(200000, '[') + std::string(200000, ']') + "}");
  try {
    mfm::map::read_map(dir / "deep.json");
    ADD_FAILURE() << "deep file accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field().rfind("building[0][0]", 0), 0u) << e.what();
    EXPECT_NE(e.message().find("nested deeper than 32 levels"), std::string::npos) << e.what();
  }
  try {
    mfm::map::read_map(dir / "garbage.json");
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).find("json.exception"), std::string::npos) << e.what();
  }
  // A number that is not finite (JSON has no NaN or Inf; 1e999 overflows): named at its path.
  json j = json::parse(good);
  j["layers"]["bx_uT"][7] = 987654321.5;
  std::string text = j.dump();
  const std::string token = "987654321.5";
  ASSERT_NE(text.find(token), std::string::npos);
  text.replace(text.find(token), token.size(), "-1e999");
  write_text(dir / "overflow.json", text);
  expect_rejected(dir / "overflow.json", "layers.bx_uT[7]", "number overflow", "overflow");
  j = json::parse(good);
  j["biases"][1]["bias_b_uT"][0] = 987654321.5;
  text = j.dump();
  text.replace(text.find(token), token.size(), "1e400");
  write_text(dir / "overflow_bias.json", text);
  expect_rejected(dir / "overflow_bias.json", "biases[1].bias_b_uT[0]", "number overflow", "overflow bias");
  // Truncated (syntax error near the end of a layer).
  write_text(dir / "truncated.json", good.substr(0, good.size() - 40));
  try {
    mfm::map::read_map(dir / "truncated.json");
    ADD_FAILURE() << "truncated file accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field().rfind("layers.spread_uT[", 0), 0u) << e.what();
  }
  // A missing file.
  EXPECT_THROW(mfm::map::read_map(dir / "absent.json"), InputError);
}

}  // namespace
