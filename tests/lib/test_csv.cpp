// The stream reader: every kind of bad input is rejected with file, line and field.
#include <gtest/gtest.h>

#include <cmath>

#include "mfm/io/csv.hpp"
#include "mfm/io/error.hpp"

namespace {

using mfm::io::ColumnSpec;
using mfm::io::InputError;
using mfm::io::Quantity;

const std::vector<ColumnSpec> kMag{{"t", Quantity::Time},
                                   {"mx", Quantity::MagneticField},
                                   {"my", Quantity::MagneticField},
                                   {"mz", Quantity::MagneticField}};

// Parses `text` and expects an InputError at `line` naming `field`, whose message contains `what`.
void expect_error(const std::string& text, std::size_t line, const std::string& field, const std::string& what) {
  try {
    mfm::io::parse_csv(text, kMag, "mag.csv");
    FAIL() << "accepted bad input:\n" << text;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "mag.csv");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(e.message().find(what), std::string::npos) << e.what();
    const std::string w = e.what();
    EXPECT_EQ(w.find('\n'), std::string::npos) << "error must be one line";
    EXPECT_EQ(w.rfind("mag.csv:" + std::to_string(line) + ":", 0), 0u) << w;
  }
}

const std::string kHeader = "t_s,mx_uT,my_uT,mz_uT\n";

TEST(Csv, ReadsAValidStream) {
  const auto t = mfm::io::parse_csv(kHeader + "0.5,1,2,3\n0.52,-4.25,5e1,6\n", kMag, "mag.csv");
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.at(1, 0), 0.52);
  EXPECT_EQ(t.at(1, 1), -4.25);
  EXPECT_EQ(t.at(1, 2), 50.0);
}

TEST(Csv, ConvertsNamedUnitsAndAcceptsAnyColumnOrder) {
  const auto t = mfm::io::parse_csv("mz_nT,t_ms,mx_mG,my_G\n1500,20,10,0.5\n", kMag, "mag.csv");
  ASSERT_EQ(t.rows(), 1u);
  EXPECT_DOUBLE_EQ(t.at(0, 0), 0.020);  // ms -> s
  EXPECT_DOUBLE_EQ(t.at(0, 1), 1.0);    // mG -> uT
  EXPECT_DOUBLE_EQ(t.at(0, 2), 50.0);   // G -> uT
  EXPECT_DOUBLE_EQ(t.at(0, 3), 1.5);    // nT -> uT
}

TEST(Csv, ToleratesCrlfAndSpaces) {
  const auto t = mfm::io::parse_csv("t_s, mx_uT ,my_uT,mz_uT\r\n1, 2 ,3,4\r\n", kMag, "mag.csv");
  EXPECT_EQ(t.at(0, 1), 2.0);
}

TEST(Csv, WriteReadRoundTripIsExact) {
  mfm::io::Table t;
  t.cols = 4;
  t.values = {0.1, 1.0 / 3.0, -2.5e-300, 48.123456789012345, 0.30000000000000004, 9999.999999999998, -0.0, 7};
  const std::string text = mfm::io::format_csv(t, kMag);
  EXPECT_EQ(text.substr(0, kHeader.size()), kHeader);
  const auto back = mfm::io::parse_csv(text, kMag, "mag.csv");
  ASSERT_EQ(back.values.size(), t.values.size());
  for (std::size_t i = 0; i < t.values.size(); ++i) EXPECT_EQ(back.values[i], t.values[i]) << i;
}

TEST(Csv, CanIgnoreUnknownColumns) {
  mfm::io::CsvOptions opt;
  opt.ignore_unknown_columns = true;
  const auto t = mfm::io::parse_csv("t_s,mode,mx_uT,my_uT,mz_uT\n1,matched,2,3,4\n2,coasting,5,6,7\n", kMag, "m.csv", opt);
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.at(1, 1), 5.0);
  // Still one field per header column.
  EXPECT_THROW(mfm::io::parse_csv("t_s,mode,mx_uT,my_uT,mz_uT\n1,2,3,4\n", kMag, "m.csv", opt), InputError);
}

// A header-less file (the Aalto data): the schema's columns in order, data from line 1, errors
// naming the canonical column tokens.
TEST(Csv, ReadsAHeaderlessFile) {
  mfm::io::CsvOptions opt;
  opt.has_header = false;
  const auto t = mfm::io::parse_csv("1,2,3,4\n2,5,6,7\n", kMag, "m.csv", opt);
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.at(0, 0), 1.0);
  EXPECT_EQ(t.at(1, 3), 7.0);
  try {
    (void)mfm::io::parse_csv("1,2,3,4\n2,5,x,7\n", kMag, "m.csv", opt);
    FAIL() << "accepted a non-number";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.field(), "my_uT");
  }
  try {
    (void)mfm::io::parse_csv("2,2,3,4\n1,5,6,7\n", kMag, "m.csv", opt);
    FAIL() << "accepted a backward time";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.field(), "t_s");
  }
  // The same text with a header expected: its first line is taken as the header and refused.
  EXPECT_THROW(mfm::io::parse_csv("1,2,3,4\n2,5,6,7\n", kMag, "m.csv"), InputError);
}

TEST(CsvBadInput, MissingColumn) { expect_error("t_s,mx_uT,my_uT\n1,2,3\n", 1, "mz_uT", "missing column"); }
TEST(CsvBadInput, ExtraColumn) { expect_error("t_s,mx_uT,my_uT,mz_uT,temp_C\n1,2,3,4,5\n", 1, "temp_C", "unexpected column"); }
TEST(CsvBadInput, DuplicateColumn) { expect_error("t_s,mx_uT,mx_uT,mz_uT\n1,2,3,4\n", 1, "mx_uT", "duplicate column"); }
TEST(CsvBadInput, UnknownUnit) { expect_error("t_s,mx_uT,my_tesla,mz_uT\n1,2,3,4\n", 1, "my_tesla", "unknown unit 'tesla'"); }
TEST(CsvBadInput, MissingField) { expect_error(kHeader + "1,2,3,4\n2,2,3\n", 3, "mz_uT", "missing field"); }
TEST(CsvBadInput, ExtraField) { expect_error(kHeader + "1,2,3,4,5\n", 2, "", "extra field"); }
TEST(CsvBadInput, NotANumber) { expect_error(kHeader + "1,2,3,4\n2,2,x3,4\n", 3, "my_uT", "expected a number, got 'x3'"); }
TEST(CsvBadInput, EmptyField) { expect_error(kHeader + "1,,3,4\n", 2, "mx_uT", "expected a number, got ''"); }
TEST(CsvBadInput, NaN) { expect_error(kHeader + "1,2,nan,4\n", 2, "my_uT", "finite"); }
TEST(CsvBadInput, Inf) { expect_error(kHeader + "1,2,3,-inf\n", 2, "mz_uT", "finite"); }
// Beyond a quantity's physical limit (a glitch or a wrong unit), in the canonical unit after conversion.
TEST(CsvBadInput, BeyondThePhysicalRange) {
  expect_error(kHeader + "1,2,50000,4\n", 2, "my_uT", "outside the physical range (magnitude at most 10000 uT)");
  expect_error("t_s,mx_nT,my_nT,mz_nT\n1,2e3,-3e10,4\n", 2, "my_nT", "outside the physical range");
  expect_error(kHeader + "1,2,3,4\n1.7976931348623157e308,2,3,4\n", 3, "t_s", "outside the physical range");
  EXPECT_NO_THROW(mfm::io::parse_csv(kHeader + "1,9999,-9999,4\n", kMag, "mag.csv"));
}
TEST(CsvBadInput, BackwardTimestamp) { expect_error(kHeader + "1,2,3,4\n0.9,2,3,4\n", 3, "t_s", "backward timestamp"); }
TEST(CsvBadInput, RepeatedTimestamp) { expect_error(kHeader + "1,2,3,4\n1,2,3,4\n", 3, "t_s", "repeated timestamp"); }
TEST(CsvBadInput, EmptyStream) { expect_error(kHeader, 2, "", "empty stream"); }
TEST(CsvBadInput, EmptyFile) { expect_error("", 1, "", "empty file"); }
TEST(CsvBadInput, TruncatedLastLine) { expect_error(kHeader + "1,2,3,4\n2,2,3,4", 3, "", "truncated last line"); }
TEST(CsvBadInput, EmptyLine) { expect_error(kHeader + "1,2,3,4\n\n2,2,3,4\n", 3, "", "empty line"); }

}  // namespace
