#pragma once
/// @file map/magnetic_map.hpp
/// The magnetic grid map of one floor (owning), and its file (docs/formats.md, "Map file").
///
/// A map holds, per cell of a regular ENU grid (mfm::GridGeometry; x east, y north), the field
/// vector in the navigation frame (east, north, up) [uT] (Eq. 7), whether the cell holds one, how
/// many survey samples were averaged into it, and their spread; plus what the map was made from:
/// floor, geodetic origin, building, the calibrated magnetometer bias of every survey recording
/// (Eqs. 1-5), creation parameters and free-form provenance. One map describes one floor.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "mfm/grid_map.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/map/wifi_fingerprints.hpp"

namespace mfm::map {

/// The calibrated hard-iron bias of one survey recording's magnetometer (Eqs. 1-5).
struct MagnetometerBias {
  std::string recording;                                  ///< recording name (e.g. its directory name)
  Eigen::Vector3d bias_b_uT = Eigen::Vector3d::Zero();    ///< in the phone body frame b [uT]
};

/// Parameters the map was created with (the cell size is the grid's, geometry().cell_m).
struct MapCreationParams {
  /// Search radius of the empty-cell interpolation (Eq. 6) [m]; 0 if no cell was interpolated.
  double interpolation_radius_m = 0;
  /// How the valid cells got their values: kFieldModelCellMean (the paper's per-cell means, Eq. 7,
  /// and Eq. 6 for empty cells) or kFieldModelGp (map/field_gp.hpp: every valid cell the posterior
  /// mean of a Gaussian process, with a predictive standard deviation per cell).
  std::string field_model = "cell-mean";
};

inline constexpr const char* kFieldModelCellMean = "cell-mean";
inline constexpr const char* kFieldModelGp = "gp";

/// Metadata of a map.
struct MagneticMapMeta {
  int floor = 0;                              ///< floor number, as in landmarks.csv
  std::optional<io::GeodeticOrigin> origin;   ///< origin of the local ENU frame; empty if not geo-referenced
  std::string building;                       ///< free text, may be empty
  std::vector<MagnetometerBias> biases;       ///< one per survey recording; empty for a simulated truth map
  MapCreationParams creation;
  std::string provenance_json = "{}";         ///< free-form JSON object, kept verbatim
  WifiFingerprintDb wifi;                     ///< the survey's Wi-Fi fingerprints; may be empty
};

/// An owning magnetic grid map. Cells are addressed (ix, iy) as in mfm::GridGeometry.
///
/// Per cell: valid or not; for a valid cell its field B_n [uT] (east, north, up), the number of
/// survey samples averaged into it (0 for a cell filled by interpolation, Eq. 6, or by sampling a
/// field), and, when that number is at least 1, the samples' spread [uT]: the RMS of |B_i - B_mean|
/// over the cell's samples (0 for a single sample). Invalid cells have count 0 and no spread.
class MagneticMap {
 public:
  /// An empty map (no cells).
  MagneticMap() = default;
  /// A map of the given geometry with every cell invalid. Throws std::invalid_argument if the
  /// geometry is not well formed.
  explicit MagneticMap(const GridGeometry<double>& geometry);

  const GridGeometry<double>& geometry() const { return geometry_; }
  int cell_count() const { return geometry_.cell_count(); }
  /// Number of valid cells.
  int valid_cell_count() const;

  /// Whether cell (ix, iy) holds a field value. Throws std::out_of_range for a cell not in the grid.
  bool valid(int ix, int iy) const;
  /// Field of a valid cell (east, north, up) [uT]. Throws std::out_of_range (no such cell) or
  /// std::logic_error (invalid cell).
  Eigen::Vector3d field_n_uT(int ix, int iy) const;
  /// Number of survey samples averaged into the cell (0 for invalid and for filled cells).
  int sample_count(int ix, int iy) const;
  /// Spread of the cell's samples [uT], or nothing if the cell has no samples.
  std::optional<double> spread_uT(int ix, int iy) const;

  /// Predictive standard deviation of the cell's field [uT] (a field model's, map/field_gp.hpp), or
  /// nothing if the cell has none (an invalid cell, or a map made without such a model).
  std::optional<double> field_sd_uT(int ix, int iy) const;
  /// Whether any cell has a predictive standard deviation.
  bool has_field_sd() const { return field_sd_cells_ > 0; }
  /// Gives valid cell (ix, iy) the predictive standard deviation sd_uT (finite, >= 0). Throws
  /// std::out_of_range, std::logic_error (invalid cell) or std::invalid_argument.
  void set_field_sd(int ix, int iy, double sd_uT);

  /// Makes cell (ix, iy) valid with field B_n_uT (finite) from `sample_count` >= 0 samples of
  /// spread `spread_uT` >= 0 (ignored, stored as none, when sample_count is 0). Throws
  /// std::out_of_range or std::invalid_argument. The cell's predictive standard deviation, if it had
  /// one, is dropped (it described the value replaced).
  void set_cell(int ix, int iy, const Eigen::Vector3d& B_n_uT, int sample_count = 0, double spread_uT = 0);
  /// Makes cell (ix, iy) invalid.
  void clear_cell(int ix, int iy);

  /// A core view of the field layer, for lookups (Eq. 20, Eqs. 27-28). Valid while this map is
  /// alive and its geometry unchanged.
  GridMapView<double> view() const {
    return GridMapView<double>(geometry_, field_n_uT_.data(), valid_.data(), corner_bits_.empty() ? nullptr : corner_bits_.data());
  }

  MagneticMapMeta meta;

 private:
  std::size_t index(int ix, int iy) const;  // throws std::out_of_range

  GridGeometry<double> geometry_{};
  std::vector<double> field_n_uT_;    // 3 per cell, (east, north, up); 0 for invalid cells
  std::vector<std::uint8_t> valid_;   // 1 per cell
  std::vector<int> sample_count_;     // 1 per cell
  std::vector<double> spread_uT_;     // 1 per cell; 0 where sample_count is 0
  std::vector<double> field_sd_uT_;   // 1 per cell; NaN where the cell has none
  int field_sd_cells_ = 0;            // cells with a field_sd_uT
  std::vector<std::uint64_t> corner_bits_;  // the matcher's corner planes (grid_map.hpp), kept in step with valid_
};

/// Current version of the map file format written by write_map().
inline constexpr int kMapFormatVersion = 1;

/// The map file's text (JSON, see docs/formats.md). Throws std::invalid_argument if the map cannot
/// be written (provenance not a JSON object, non-finite metadata, malformed geometry).
std::string format_map(const MagneticMap& map);

/// Parses and validates a map file's text; `file_label` names it in errors. Throws
/// io::InputError (line 0, field = JSON path such as "layers.bx_uT[17]").
MagneticMap parse_map(const std::string& text, const std::string& file_label);

/// Reads and validates a map file (plain or gzip-compressed, detected by content). Throws
/// io::InputError naming the file and the JSON path of the offending field.
MagneticMap read_map(const std::filesystem::path& path);

/// Writes a map file atomically. An existing file is an error (std::runtime_error) unless
/// `overwrite`. Throws std::invalid_argument as format_map().
void write_map(const MagneticMap& map, const std::filesystem::path& path, bool overwrite);

/// A field given as a function of the position (x east, y north) [m], returning the field
/// (east, north, up) [uT] in the navigation frame.
using FieldFunction = std::function<Eigen::Vector3d(const Eigen::Vector2d& p_xy_m)>;

/// Samples a field at every cell centre of `geometry`: each cell is valid with sample count 0,
/// except where the field is not finite there (e.g. outside a simulated building), which leaves the
/// cell invalid. Metadata is default (interpolation radius 0, no biases); set it as needed.
/// Throws std::invalid_argument if the geometry is not well formed.
MagneticMap sample_map_from_field(const GridGeometry<double>& geometry, const FieldFunction& field_n_uT);

}  // namespace mfm::map
