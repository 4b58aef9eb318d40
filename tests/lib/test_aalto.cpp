// The Aalto robot data (Solin et al. 2018): the strict reader, and the real-data measurement of map
// building (a map from sequences 1-3 predicting the field along sequence 4).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "mfm/eval/map_prediction.hpp"
#include "mfm/io/aalto.hpp"
#include "mfm/io/error.hpp"
#include "mfm/map/rasterize.hpp"
#include "test_data.hpp"

namespace {

using mfm::io::InputError;

std::vector<mfm::io::FieldSample> parse(const std::string& t, const std::string& loc, const std::string& mag) {
  return mfm::io::parse_aalto_sequence(t, loc, mag, "4-time.csv", "4-loc.csv", "4-mag.csv");
}

// The error's one line, or "" if none was thrown.
std::string error_of(const std::string& t, const std::string& loc, const std::string& mag) {
  try {
    parse(t, loc, mag);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(AaltoReader, ParsesThreeFiles) {
  const auto s = parse("16.3\n16.32\r\n", "1.7872,-1.7325\n 1.5 , -2\n", "-11.522,4.008,-51.844\n1,2,3\n");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].t_s, 16.3);
  EXPECT_EQ(s[0].p_xy_m, Eigen::Vector2d(1.7872, -1.7325));
  EXPECT_EQ(s[0].B_n_uT, Eigen::Vector3d(-11.522, 4.008, -51.844));
  EXPECT_EQ(s[1].t_s, 16.32);
  EXPECT_EQ(s[1].p_xy_m, Eigen::Vector2d(1.5, -2));
}

TEST(AaltoReader, BadInputNamesFileLineAndField) {
  const std::string t = "1\n2\n", loc = "0,0\n1,1\n", mag = "1,2,3\n4,5,6\n";
  EXPECT_EQ(error_of(t, loc, mag), "");
  EXPECT_EQ(error_of(t, loc, "1,2,3\n4,5\n"), "4-mag.csv:2: field 'bz_uT': missing field (line has 2 of 3 fields)");
  EXPECT_EQ(error_of(t, "0,0\n1,1,1\n", mag), "4-loc.csv:2: extra field (line has 3 fields, expected 2)");
  EXPECT_EQ(error_of(t, "0,x\n1,1\n", mag), "4-loc.csv:1: field 'y_m': expected a number, got 'x'");
  EXPECT_EQ(error_of(t, "0,\n1,1\n", mag), "4-loc.csv:1: field 'y_m': expected a number, got ''");
  EXPECT_EQ(error_of(t, loc, "1,nan,3\n4,5,6\n"), "4-mag.csv:1: field 'by_uT': expected a finite number, got 'nan'");
  EXPECT_EQ(error_of("1\n\n", loc, mag), "4-time.csv:2: empty line");
  EXPECT_EQ(error_of("1\n2", loc, mag), "4-time.csv:2: truncated last line (no newline at end of file)");
  EXPECT_EQ(error_of("", loc, mag), "4-time.csv:1: empty file");
  EXPECT_EQ(error_of("2\n1\n", loc, mag), "4-time.csv:2: field 't_s': backward timestamp 1 (must increase strictly; previous row 1)");
  EXPECT_EQ(error_of("1\n1\n", loc, mag), "4-time.csv:2: field 't_s': repeated timestamp 1 (must increase strictly; previous row 1)");
  EXPECT_EQ(error_of(t, "0,0\n", mag), "4-loc.csv:2: 1 lines where 4-time.csv has 2");
  EXPECT_EQ(error_of(t, loc, "1,2,3\n4,5,6\n7,8,9\n"), "4-mag.csv:3: 3 lines where 4-time.csv has 2");
  try {
    mfm::io::read_aalto_sequence("/nonexistent/aalto", 4);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/aalto/4-time.csv");
    EXPECT_EQ(e.line(), 0u);
  }
}

TEST(AaltoReader, ReadsSequence4) {
  MFM_REQUIRE_DATA(dir, "aalto_magnetic/invensense");
  const auto s = mfm::io::read_aalto_sequence(dir, 4);
  ASSERT_EQ(s.size(), 7332u);
  EXPECT_EQ(s.front().t_s, 16.3);
  EXPECT_EQ(s.front().p_xy_m, Eigen::Vector2d(1.7872, -1.7325));
  EXPECT_EQ(s.front().B_n_uT, Eigen::Vector3d(-11.522, 4.008, -51.844));
  EXPECT_EQ(s.back().t_s, 162.92);
}

// Map from sequences 1-3 (0.3 m cells, Eq. 6 radius 1 m), field predicted along sequence 4.
// Measured (errors predicted - measured, RMS in uT, bilinear / nearest cell / mean field):
//   invensense  x 4.79 / 5.62 / 10.73   y 4.07 / 4.60 / 7.54   z 4.24 / 5.52 / 11.77   |B| 3.75 / 5.30 / 10.30
//   nexus       x 4.00 / 4.70 / 10.01   y 3.83 / 4.27 / 7.24   z 4.25 / 5.43 / 11.62   |B| 4.00 / 5.22 / 10.03
// and 100 % of sequence 4 covered. The margins asserted: bilinear below 0.65 x the mean field in every
// component (measured ratios 0.36-0.54) and below the nearest cell.
TEST(AaltoMap, BilinearMapBeatsMeanFieldOnSequence4) {
  for (const char* sensor : {"invensense", "nexus"}) {
    MFM_REQUIRE_DATA(dir, std::string("aalto_magnetic/") + sensor);
    std::vector<mfm::io::FieldSample> train;
    for (int k : {1, 2, 3}) {
      const auto s = mfm::io::read_aalto_sequence(dir, k);
      train.insert(train.end(), s.begin(), s.end());
    }
    const auto test = mfm::io::read_aalto_sequence(dir, 4);
    mfm::map::RasterStats cells;
    const auto map = mfm::map::rasterize(train, mfm::map::RasterOptions{}, &cells);
    EXPECT_GT(cells.measured_cells, 200) << sensor;
    const auto r = mfm::eval::evaluate_field_prediction(map, test, mfm::eval::mean_field(train));
    EXPECT_EQ(r.test_samples, test.size());
    EXPECT_GT(r.coverage(), 0.99) << sensor;
    const std::pair<const char*, const mfm::eval::ErrorStats mfm::eval::FieldErrorStats::*> comps[] = {
        {"x", &mfm::eval::FieldErrorStats::x},
        {"y", &mfm::eval::FieldErrorStats::y},
        {"z", &mfm::eval::FieldErrorStats::z},
        {"|B|", &mfm::eval::FieldErrorStats::magnitude}};
    for (const auto& [name, c] : comps) {
      const double bil = (r.bilinear.*c).rms, near = (r.nearest.*c).rms, mean = (r.mean_field.*c).rms;
      EXPECT_EQ((r.bilinear.*c).n, r.covered);
      EXPECT_LT(bil, 0.65 * mean) << sensor << " " << name << ": bilinear " << bil << ", mean field " << mean;
      EXPECT_LT(bil, near) << sensor << " " << name << ": bilinear " << bil << ", nearest " << near;
      EXPECT_LT(bil, 5.0) << sensor << " " << name;
    }
  }
}

}  // namespace
