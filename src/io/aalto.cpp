#include "mfm/io/aalto.hpp"

#include <algorithm>

#include "mfm/io/csv.hpp"
#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::io {

namespace {

/// A header-less file of the schema's numeric columns (io/csv.hpp's strict parser): row-major values.
std::vector<double> parse_columns(const std::string& text, const std::vector<ColumnSpec>& schema,
                                  const std::string& label) {
  CsvOptions o;
  o.has_header = false;
  return parse_csv(text, schema, label, o).values;
}

}  // namespace

AaltoSequenceFiles aalto_sequence_files(const std::filesystem::path& sensor_dir, int sequence) {
  const std::string n = std::to_string(sequence);
  return {sensor_dir / (n + "-time.csv"), sensor_dir / (n + "-loc.csv"), sensor_dir / (n + "-mag.csv")};
}

std::vector<FieldSample> parse_aalto_sequence(const std::string& time_text, const std::string& loc_text,
                                              const std::string& mag_text, const std::string& time_label,
                                              const std::string& loc_label, const std::string& mag_label) {
  // The time file's column is checked to increase strictly by the parser (a Time first column).
  const std::vector<double> t = parse_columns(time_text, {{"t", Quantity::Time}}, time_label);
  const std::vector<double> xy =
      parse_columns(loc_text, {{"x", Quantity::Length}, {"y", Quantity::Length}}, loc_label);
  const std::vector<double> b = parse_columns(
      mag_text, {{"bx", Quantity::MagneticField}, {"by", Quantity::MagneticField}, {"bz", Quantity::MagneticField}},
      mag_label);
  const std::size_t n = t.size();
  auto check_rows = [&](std::size_t rows, const std::string& label) {
    if (rows != n)
      throw InputError(label, std::min(rows, n) + 1, "",
                       std::to_string(rows) + " lines where " + time_label + " has " + std::to_string(n));
  };
  check_rows(xy.size() / 2, loc_label);
  check_rows(b.size() / 3, mag_label);
  std::vector<FieldSample> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    out[i].t_s = t[i];
    out[i].p_xy_m = Eigen::Vector2d(xy[2 * i], xy[2 * i + 1]);
    out[i].B_n_uT = Eigen::Vector3d(b[3 * i], b[3 * i + 1], b[3 * i + 2]);
  }
  return out;
}

std::vector<FieldSample> read_aalto_sequence(const std::filesystem::path& sensor_dir, int sequence) {
  const AaltoSequenceFiles f = aalto_sequence_files(sensor_dir, sequence);
  // Read in order, so that the first missing file is the one named.
  const std::string time_text = read_text_file(f.time);
  const std::string loc_text = read_text_file(f.loc);
  const std::string mag_text = read_text_file(f.mag);
  return parse_aalto_sequence(time_text, loc_text, mag_text, f.time.string(), f.loc.string(), f.mag.string());
}

}  // namespace mfm::io
