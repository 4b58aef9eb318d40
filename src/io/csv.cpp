#include "mfm/io/csv.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>

#include "mfm/io/error.hpp"
#include "mfm/types.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::io {

namespace {

struct Unit {
  std::string_view token;
  double to_canonical;
};

constexpr double kPi = 3.141592653589793238462643383279502884;

// The first unit of each list is the canonical one.
constexpr std::array<Unit, 4> kTimeUnits{{{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"ns", 1e-9}}};
constexpr std::array<Unit, 2> kAccUnits{{{"mps2", 1.0}, {"g", 9.80665}}};
constexpr std::array<Unit, 2> kRateUnits{{{"radps", 1.0}, {"dps", kPi / 180.0}}};
constexpr std::array<Unit, 4> kMagUnits{{{"uT", 1.0}, {"nT", 1e-3}, {"mG", 0.1}, {"G", 100.0}}};
constexpr std::array<Unit, 3> kLengthUnits{{{"m", 1.0}, {"cm", 1e-2}, {"mm", 1e-3}}};
constexpr std::array<Unit, 2> kAngleUnits{{{"rad", 1.0}, {"deg", kPi / 180.0}}};

struct UnitList {
  const Unit* begin;
  std::size_t size;
};

template <std::size_t N>
constexpr UnitList list(const std::array<Unit, N>& a) {
  return {a.data(), N};
}

UnitList units_of(Quantity q) {
  switch (q) {
    case Quantity::Time: return list(kTimeUnits);
    case Quantity::Acceleration: return list(kAccUnits);
    case Quantity::AngularRate: return list(kRateUnits);
    case Quantity::MagneticField: return list(kMagUnits);
    case Quantity::Length: return list(kLengthUnits);
    case Quantity::Angle: return list(kAngleUnits);
    case Quantity::Dimensionless: break;
  }
  return {nullptr, 0};
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::string expected_header(const std::vector<ColumnSpec>& schema) {
  std::string out;
  for (const auto& c : schema) {
    if (!out.empty()) out += ',';
    out += header_token(c);
  }
  return out;
}

std::string known_units(Quantity q) {
  const UnitList u = units_of(q);
  std::string out;
  for (std::size_t i = 0; i < u.size; ++i) {
    if (i) out += ", ";
    out += u.begin[i].token;
  }
  return out;
}

// Splits `line` at commas into `out` (views into line).
void split(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return;
    }
    out.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

}  // namespace

double physical_limit(Quantity q) {
  switch (q) {
    case Quantity::Time: return sensor_limits::kTime_s;
    case Quantity::Acceleration: return sensor_limits::kAcceleration_mps2;
    case Quantity::AngularRate: return sensor_limits::kAngularRate_radps;
    case Quantity::MagneticField: return sensor_limits::kMagneticField_uT;
    case Quantity::Length: return 1e7;
    case Quantity::Angle: return 1e4;
    case Quantity::Dimensionless: return 1e9;
  }
  return 0;
}

std::string physical_range_message(std::string_view text, Quantity q) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%g", physical_limit(q));
  std::string limit = buf;
  if (const std::string_view u = canonical_unit(q); !u.empty()) limit += " " + std::string(u);
  return "'" + std::string(text) + "' is outside the physical range (magnitude at most " + limit + ")";
}

std::string_view canonical_unit(Quantity q) {
  const UnitList u = units_of(q);
  return u.size ? u.begin[0].token : std::string_view();
}

std::string header_token(const ColumnSpec& c) {
  const std::string_view unit = canonical_unit(c.quantity);
  std::string tok(c.name);
  if (!unit.empty()) {
    tok += '_';
    tok += unit;
  }
  return tok;
}

Table parse_csv(std::string_view text, const std::vector<ColumnSpec>& schema,
                const std::string& file_label, const CsvOptions& options) {
  const std::size_t ncol = schema.size();
  if (text.empty())
    throw InputError(file_label, 1, "", options.has_header ? "empty file, expected header '" + expected_header(schema) + "'"
                                                           : std::string("empty file"));
  if (text.back() != '\n') {
    std::size_t last_line = 1;
    for (char ch : text) last_line += ch == '\n';
    throw InputError(file_label, last_line, "", "truncated last line (no newline at end of file)");
  }

  // Header: map each schema column to its position in the file and its unit factor.
  std::vector<std::string_view> fields;
  std::vector<int> file_col_of(ncol, -1);
  std::vector<double> factor(ncol, 1.0);
  std::vector<double> limit(ncol);
  for (std::size_t c = 0; c < ncol; ++c) limit[c] = physical_limit(schema[c].quantity);
  std::vector<std::string> names;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  if (!options.has_header) {
    for (std::size_t c = 0; c < ncol; ++c) {
      file_col_of[c] = static_cast<int>(c);
      names.push_back(header_token(schema[c]));
    }
    pos = std::string_view::npos;  // data from the first line on
  } else {
    pos = text.find('\n');
    split(text.substr(0, pos), fields);
    for (std::size_t f = 0; f < fields.size(); ++f) {
      const std::string_view tok = fields[f];
      if (tok.empty())
        throw InputError(file_label, 1, "", "empty column name at column " + std::to_string(f + 1));
      std::optional<std::size_t> match;
      std::string_view unit;
      for (std::size_t c = 0; c < ncol && !match; ++c) {
        if (schema[c].quantity == Quantity::Dimensionless) {
          if (tok == schema[c].name) match = c;
        } else if (tok.size() > schema[c].name.size() + 1 && tok.substr(0, schema[c].name.size()) == schema[c].name &&
                   tok[schema[c].name.size()] == '_') {
          match = c;
          unit = tok.substr(schema[c].name.size() + 1);
        }
      }
      if (!match && options.ignore_unknown_columns) continue;
      if (!match) {
        // A dimensionless column given a unit, e.g. "qw_rad", is an unknown unit, not a stray column.
        for (std::size_t c = 0; c < ncol; ++c)
          if (schema[c].quantity == Quantity::Dimensionless && tok.size() > schema[c].name.size() &&
              tok.substr(0, schema[c].name.size() + 1) == std::string(schema[c].name) + "_")
            throw InputError(file_label, 1, std::string(tok),
                             "unknown unit: column '" + std::string(schema[c].name) + "' is dimensionless");
        throw InputError(file_label, 1, std::string(tok),
                         "unexpected column (expected header '" + expected_header(schema) + "')");
      }
      const std::size_t c = *match;
      if (file_col_of[c] >= 0) throw InputError(file_label, 1, std::string(tok), "duplicate column");
      file_col_of[c] = static_cast<int>(f);
      if (schema[c].quantity != Quantity::Dimensionless) {
        const UnitList u = units_of(schema[c].quantity);
        std::optional<double> k;
        for (std::size_t i = 0; i < u.size; ++i)
          if (u.begin[i].token == unit) k = u.begin[i].to_canonical;
        if (!k)
          throw InputError(file_label, 1, std::string(tok),
                           "unknown unit '" + std::string(unit) + "' (known: " + known_units(schema[c].quantity) + ")");
        factor[c] = *k;
      }
    }
    for (std::size_t c = 0; c < ncol; ++c)
      if (file_col_of[c] < 0)
        throw InputError(file_label, 1, header_token(schema[c]),
                         "missing column (expected header '" + expected_header(schema) + "')");
    line_no = 1;
    names.resize(fields.size());
    for (std::size_t f = 0; f < fields.size(); ++f) names[f] = std::string(fields[f]);
  }

  Table table;
  table.cols = ncol;
  const bool timed = ncol > 0 && schema[0].quantity == Quantity::Time;
  double prev_t = 0;
  std::size_t start = pos == std::string_view::npos ? 0 : pos + 1;
  while (start < text.size()) {
    ++line_no;
    const std::size_t end = text.find('\n', start);  // exists: text ends in '\n'
    const std::string_view line = text.substr(start, end - start);
    start = end + 1;
    if (trim(line).empty()) throw InputError(file_label, line_no, "", "empty line");
    split(line, fields);
    if (fields.size() < names.size())
      throw InputError(file_label, line_no, names[fields.size()],
                       "missing field (line has " + std::to_string(fields.size()) + " of " +
                           std::to_string(names.size()) + " fields)");
    if (fields.size() > names.size())
      throw InputError(file_label, line_no, "", "extra field (line has " + std::to_string(fields.size()) + " fields, " +
                                                    (options.has_header ? "header has " : "expected ") +
                                                    std::to_string(names.size()) + ")");
    for (std::size_t c = 0; c < ncol; ++c) {
      const auto f = static_cast<std::size_t>(file_col_of[c]);
      const std::string_view s = fields[f];
      double v = 0;
      const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (s.empty() || ec != std::errc() || ptr != s.data() + s.size())
        throw InputError(file_label, line_no, names[f], "expected a number, got '" + std::string(s) + "'");
      if (!std::isfinite(v))
        throw InputError(file_label, line_no, names[f], "expected a finite number, got '" + std::string(s) + "'");
      v *= factor[c];
      if (!(std::abs(v) <= limit[c]))
        throw InputError(file_label, line_no, names[f], physical_range_message(s, schema[c].quantity));
      if (timed && c == 0) {
        if (table.values.size() > 0 && !(v > prev_t))
          throw InputError(file_label, line_no, names[f],
                           std::string(v == prev_t ? "repeated" : "backward") + " timestamp " + std::string(s) +
                               " (must increase strictly; previous row " + std::to_string(line_no - 1) + ")");
        prev_t = v;
      }
      table.values.push_back(v);
    }
  }
  if (table.values.empty()) throw InputError(file_label, 2, "", "empty stream: header but no data rows");
  return table;
}

Table read_csv(const std::filesystem::path& path, const std::vector<ColumnSpec>& schema,
               const CsvOptions& options) {
  return parse_csv(read_text_file(path), schema, path.string(), options);
}

std::string format_csv(const Table& table, const std::vector<ColumnSpec>& schema) {
  std::string out = expected_header(schema);
  out += '\n';
  out.reserve(out.size() + table.values.size() * 12);
  char buf[64];
  for (std::size_t r = 0; r < table.rows(); ++r) {
    for (std::size_t c = 0; c < table.cols; ++c) {
      if (c) out += ',';
      const auto res = std::to_chars(buf, buf + sizeof buf, table.at(r, c));
      out.append(buf, res.ptr);
    }
    out += '\n';
  }
  return out;
}

}  // namespace mfm::io
