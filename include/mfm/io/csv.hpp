#pragma once
/// @file io/csv.hpp
/// Strict reader and exact writer of the recording format's CSV streams (docs/formats.md).
///
/// A stream file is a header row of `name_unit` tokens (or a bare `name` for dimensionless
/// columns) followed by one row per sample, comma-separated, each line ending in '\n'. The first
/// column is time and must increase strictly. Units named in the header are converted to the
/// canonical unit of their quantity on reading; an unknown unit, a missing or extra column, a
/// non-number, NaN or Inf, a value beyond its quantity's physical_limit, a repeated or backward timestamp, an empty stream and a truncated last
/// line are errors naming file, line and field.

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace mfm::io {

/// Physical quantity of a column; decides which units its header may name.
enum class Quantity { Time, Acceleration, AngularRate, MagneticField, Length, Angle, Dimensionless };

/// One column of a stream schema. `name` is the header name without unit, e.g. "mx".
struct ColumnSpec {
  std::string_view name;
  Quantity quantity;
};

/// The largest magnitude a value of quantity `q` may have, in its canonical unit: time 1e10 s,
/// acceleration 2000 m/s^2 (about 200 g), angular rate 100 rad/s, magnetic field 10 000 uT, length
/// 1e7 m, angle 1e4 rad, dimensionless 1e9. Beyond it a value is not a measurement (a glitch, a
/// wrong unit): the readers refuse it, naming file, line and field (docs/formats.md).
double physical_limit(Quantity q);

/// The readers' message for `text`, a value of quantity `q` beyond physical_limit(q):
/// "'<text>' is outside the physical range (magnitude at most 10000 uT)".
std::string physical_range_message(std::string_view text, Quantity q);

/// Canonical unit token of a quantity ("s", "mps2", "radps", "uT", "m", "rad"; "" dimensionless).
std::string_view canonical_unit(Quantity q);

/// Header token of a column in canonical units, e.g. "mx_uT", "qw".
std::string header_token(const ColumnSpec& c);

/// A parsed stream: row-major values in canonical units, columns in schema order.
struct Table {
  std::size_t cols = 0;
  std::vector<double> values;
  std::size_t rows() const { return cols ? values.size() / cols : 0; }
  double at(std::size_t row, std::size_t col) const { return values[row * cols + col]; }
};

struct CsvOptions {
  /// Accept header columns that are not in the schema and skip their values unparsed (for files
  /// such as trajectories that carry extra, possibly textual, columns). The row must still have
  /// as many fields as the header.
  bool ignore_unknown_columns = false;
  /// False: the file has no header row; its columns are the schema's, in schema order and canonical
  /// units, and data starts on line 1 (e.g. the Aalto data's plain numeric files). Error messages
  /// name the columns by their canonical header tokens.
  bool has_header = true;
};

/// Parses CSV text (the contents of `file_label`, used in error messages) against `schema`.
/// Header columns may come in any order; the table has schema order. Throws InputError.
Table parse_csv(std::string_view text, const std::vector<ColumnSpec>& schema,
                const std::string& file_label, const CsvOptions& options = {});

/// Reads and parses a stream file. Throws InputError.
Table read_csv(const std::filesystem::path& path, const std::vector<ColumnSpec>& schema,
               const CsvOptions& options = {});

/// Formats a table as CSV in canonical units. Numbers are written in the shortest form that reads
/// back to the same double, so a write/read round trip changes nothing.
std::string format_csv(const Table& table, const std::vector<ColumnSpec>& schema);

}  // namespace mfm::io
