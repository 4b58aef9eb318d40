#include "mfm/io/aalto.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string_view>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::io {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// A header-less file of `names.size()` numeric columns: row-major values.
std::vector<double> parse_columns(const std::string& text, const std::vector<const char*>& names,
                                  const std::string& label) {
  std::vector<double> values;
  if (text.empty()) throw InputError(label, 1, "", "empty file");
  if (text.back() != '\n') {
    std::size_t lines = 1;
    for (char c : text) lines += c == '\n' ? 1 : 0;
    throw InputError(label, lines, "", "last line has no newline (truncated file?)");
  }
  std::size_t start = 0, line_no = 0;
  while (start < text.size()) {
    ++line_no;
    const std::size_t end = text.find('\n', start);
    std::string_view line(text.data() + start, end - start);
    start = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (trim(line).empty()) throw InputError(label, line_no, "", "empty line");
    std::size_t col = 0, pos = 0;
    for (;;) {
      const std::size_t comma = line.find(',', pos);
      const std::string_view field = trim(line.substr(pos, comma == std::string_view::npos ? comma : comma - pos));
      if (col >= names.size())
        throw InputError(label, line_no, "", "extra field (expected " + std::to_string(names.size()) + " fields)");
      double v = 0;
      const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
      if (field.empty() || ec != std::errc() || ptr != field.data() + field.size())
        throw InputError(label, line_no, names[col], "expected a number, got '" + std::string(field) + "'");
      if (!std::isfinite(v))
        throw InputError(label, line_no, names[col], "expected a finite number, got '" + std::string(field) + "'");
      values.push_back(v);
      ++col;
      if (comma == std::string_view::npos) break;
      pos = comma + 1;
    }
    if (col < names.size())
      throw InputError(label, line_no, names[col],
                       "missing field (line has " + std::to_string(col) + " of " + std::to_string(names.size()) +
                           " fields)");
  }
  return values;
}

}  // namespace

AaltoSequenceFiles aalto_sequence_files(const std::filesystem::path& sensor_dir, int sequence) {
  const std::string n = std::to_string(sequence);
  return {sensor_dir / (n + "-time.csv"), sensor_dir / (n + "-loc.csv"), sensor_dir / (n + "-mag.csv")};
}

std::vector<map::FieldSample> parse_aalto_sequence(const std::string& time_text, const std::string& loc_text,
                                                   const std::string& mag_text, const std::string& time_label,
                                                   const std::string& loc_label, const std::string& mag_label) {
  const std::vector<double> t = parse_columns(time_text, {"t_s"}, time_label);
  const std::vector<double> xy = parse_columns(loc_text, {"x_m", "y_m"}, loc_label);
  const std::vector<double> b = parse_columns(mag_text, {"bx_uT", "by_uT", "bz_uT"}, mag_label);
  const std::size_t n = t.size();
  auto check_rows = [&](std::size_t rows, const std::string& label) {
    if (rows != n)
      throw InputError(label, std::min(rows, n) + 1, "",
                       std::to_string(rows) + " lines where " + time_label + " has " + std::to_string(n));
  };
  check_rows(xy.size() / 2, loc_label);
  check_rows(b.size() / 3, mag_label);
  std::vector<map::FieldSample> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0 && !(t[i] > t[i - 1]))
      throw InputError(time_label, i + 1, "t_s",
                       std::string(t[i] == t[i - 1] ? "repeated" : "backward") + " time (must increase strictly)");
    out[i].t_s = t[i];
    out[i].p_xy_m = Eigen::Vector2d(xy[2 * i], xy[2 * i + 1]);
    out[i].B_n_uT = Eigen::Vector3d(b[3 * i], b[3 * i + 1], b[3 * i + 2]);
  }
  return out;
}

std::vector<map::FieldSample> read_aalto_sequence(const std::filesystem::path& sensor_dir, int sequence) {
  const AaltoSequenceFiles f = aalto_sequence_files(sensor_dir, sequence);
  // Read in order, so that the first missing file is the one named.
  const std::string time_text = read_text_file(f.time);
  const std::string loc_text = read_text_file(f.loc);
  const std::string mag_text = read_text_file(f.mag);
  return parse_aalto_sequence(time_text, loc_text, mag_text, f.time.string(), f.loc.string(), f.mag.string());
}

}  // namespace mfm::io
