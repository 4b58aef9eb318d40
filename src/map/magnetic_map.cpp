#include "mfm/map/magnetic_map.hpp"

#include <climits>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <vector>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "../io/json_text.hpp"
#include "mfm/io/wifi_csv.hpp"

namespace mfm::map {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kFormatName = "mfm-map";
constexpr const char* kNavFrame = io::kNavigationFrameName;
constexpr int kFieldComponents = GridMapView<double>::kFieldComponents;
constexpr int kEast = 0, kNorth = 1, kUp = 2;
/// Largest number of cells: the core view indexes field components with an int.
constexpr long long kMaxCells = INT_MAX / kFieldComponents;

// Names of the per-cell layers in the file, in the order they are written.
constexpr const char* kLayerField[kFieldComponents] = {"bx_uT", "by_uT", "bz_uT"};  // east, north, up
constexpr const char* kLayerCount = "count";
constexpr const char* kLayerSpread = "spread_uT";
constexpr const char* kLayerFieldSd = "field_sd_uT";  // optional: written when a cell has one

void check_geometry(const GridGeometry<double>& g, const char* who) {
  if (!g.is_well_formed())
    throw std::invalid_argument(std::string(who) +
                                ": grid geometry needs nx, ny >= 1 and a finite positive cell size and origin");
  if (static_cast<long long>(g.nx) * static_cast<long long>(g.ny) > kMaxCells)
    throw std::invalid_argument(std::string(who) + ": grid has too many cells");
}

// --- JSON reading helpers: every error names the file and the JSON path of the field. ---------

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& msg) {
  throw io::InputError(file, 0, field, msg);
}

std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string at_index(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }

const json& member(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const auto it = obj.find(key);
  if (it == obj.end()) fail(file, join(path, key), "missing");
  return *it;
}

const json& object_member(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const json& v = member(obj, key, path, file);
  if (!v.is_object()) fail(file, join(path, key), "expected an object");
  return v;
}

// Every key of `allowed` must be there; those of `optional` may be.
void check_keys(const json& obj, std::initializer_list<const char*> allowed, const std::string& path,
                const std::string& file, std::initializer_list<const char*> optional = {}) {
  for (const auto& item : obj.items()) {
    bool known = false;
    for (const char* a : allowed) known = known || item.key() == a;
    for (const char* a : optional) known = known || item.key() == a;
    if (!known) fail(file, join(path, item.key()), "unknown key");
  }
  for (const char* a : allowed)
    if (!obj.contains(a)) fail(file, join(path, a), "missing");
}

double as_number(const json& v, const std::string& field, const std::string& file) {
  if (!v.is_number()) fail(file, field, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(file, field, "expected a finite number");
  return d;
}

double number_member(const json& obj, const char* key, const std::string& path, const std::string& file) {
  return as_number(member(obj, key, path, file), join(path, key), file);
}

long long as_integer(const json& v, long long lo, long long hi, const std::string& field, const std::string& file) {
  if (!v.is_number_integer()) fail(file, field, "expected an integer");
  const bool too_big = v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi);
  const long long x = too_big ? hi + 1 : v.get<long long>();
  if (x < lo || x > hi)
    fail(file, field, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return x;
}

// Element i of the array at `path`: the number (integer) checked as as_number (as_integer), its
// field name spelled out only for an error (a map has 3 x 10^5 values or more).
double number_at(const io::detail::JsonScalar& v, const std::string& path, std::size_t i, const std::string& file) {
  using Kind = io::detail::JsonScalar::Kind;
  if ((v.kind == Kind::kFloat || v.kind == Kind::kUnsigned || v.kind == Kind::kInteger) && std::isfinite(v.value))
    return v.value;
  return as_number(v.to_json(), at_index(path, i), file);
}

int count_at(const io::detail::JsonScalar& v, const std::string& path, std::size_t i, const std::string& file) {
  if (v.kind == io::detail::JsonScalar::Kind::kUnsigned && v.value <= double(INT_MAX)) return static_cast<int>(v.value);
  return static_cast<int>(as_integer(v.to_json(), 0, INT_MAX, at_index(path, i), file));
}

std::string string_member(const json& obj, const char* key, const std::string& path, const std::string& file) {
  const json& v = member(obj, key, path, file);
  if (!v.is_string()) fail(file, join(path, key), "expected a string");
  return v.get<std::string>();
}

// A per-cell layer: an array of exactly nx * ny entries, read into `column` by the parser (the
// tree holds the array empty).
using Column = std::vector<io::detail::JsonScalar>;
const Column& layer(const json& layers, const char* key, const Column& column, std::size_t cells, const std::string& file) {
  const std::string field = join("layers", key);
  const json& v = member(layers, key, "layers", file);
  if (!v.is_array()) fail(file, field, "expected an array of one entry per cell");
  if (column.size() != cells)
    fail(file, field,
         "has " + std::to_string(column.size()) + " entries, expected nx * ny = " + std::to_string(cells));
  return column;
}

json origin_json(const std::optional<io::GeodeticOrigin>& o) {
  if (!o) return nullptr;
  return {{"lat_deg", o->lat_deg}, {"lon_deg", o->lon_deg}, {"height_m", o->height_m}};
}

/// SAX handler that follows the JSON path of the value being parsed, so that a syntax error (or a
/// number that overflows to infinity, which nlohmann rejects) can be reported at its field.
struct JsonPathTracker {
  struct Level {
    bool is_array = false;
    std::size_t index = 0;  // arrays: index of the element being parsed
    std::string key;        // objects: key of the member being parsed
  };
  std::vector<Level> stack;
  std::string error_path;

  std::string path() const {
    std::string p;
    for (const Level& l : stack) p = l.is_array ? at_index(p, l.index) : join(p, l.key);
    return p;
  }
  bool done() {
    if (!stack.empty() && stack.back().is_array) ++stack.back().index;
    return true;
  }
  bool null() { return done(); }
  bool boolean(bool) { return done(); }
  bool number_integer(json::number_integer_t) { return done(); }
  bool number_unsigned(json::number_unsigned_t) { return done(); }
  bool number_float(json::number_float_t, const std::string&) { return done(); }
  bool string(std::string&) { return done(); }
  bool binary(json::binary_t&) { return done(); }
  bool start_object(std::size_t) { return push({false, 0, ""}); }
  bool key(std::string& k) {
    stack.back().key = k;
    return true;
  }
  bool end_object() {
    stack.pop_back();
    return done();
  }
  bool start_array(std::size_t) { return push({true, 0, ""}); }
  // Deeper than the parser allows: stop there, and report it at this path.
  bool push(Level l) {
    if (stack.size() >= static_cast<std::size_t>(io::detail::kMaxJsonDepth)) {
      error_path = path();
      return false;
    }
    stack.push_back(std::move(l));
    return true;
  }
  bool end_array() {
    stack.pop_back();
    return done();
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) {
    error_path = path();
    return false;
  }
};

bool all_finite(std::initializer_list<double> values) {
  for (double v : values)
    if (!std::isfinite(v)) return false;
  return true;
}

}  // namespace

// --- MagneticMap -----------------------------------------------------------------------------

MagneticMap::MagneticMap(const GridGeometry<double>& geometry) : geometry_(geometry) {
  check_geometry(geometry, "MagneticMap");
  const auto n = static_cast<std::size_t>(geometry.cell_count());
  field_n_uT_.assign(kFieldComponents * n, 0.0);
  valid_.assign(n, 0);
  sample_count_.assign(n, 0);
  spread_uT_.assign(n, 0.0);
  field_sd_uT_.assign(n, std::numeric_limits<double>::quiet_NaN());
  corner_bits_.assign(grid_corner_bits_size(geometry.nx, geometry.ny), 0);
  grid_corner_bits_fill(geometry.nx, geometry.ny, valid_.data(), corner_bits_.data());
}

std::size_t MagneticMap::index(int ix, int iy) const {
  if (!geometry_.contains_cell(ix, iy))
    throw std::out_of_range("MagneticMap: cell (" + std::to_string(ix) + ", " + std::to_string(iy) +
                            ") is not in the " + std::to_string(geometry_.nx) + " x " +
                            std::to_string(geometry_.ny) + " grid");
  return static_cast<std::size_t>(geometry_.linear_index(ix, iy));
}

int MagneticMap::valid_cell_count() const {
  int n = 0;
  for (const std::uint8_t v : valid_) n += v != 0 ? 1 : 0;
  return n;
}

bool MagneticMap::valid(int ix, int iy) const { return valid_[index(ix, iy)] != 0; }

Eigen::Vector3d MagneticMap::field_n_uT(int ix, int iy) const {
  const std::size_t i = index(ix, iy);
  if (!valid_[i]) throw std::logic_error("MagneticMap: cell has no field value");
  return Eigen::Map<const Eigen::Vector3d>(field_n_uT_.data() + kFieldComponents * i);
}

int MagneticMap::sample_count(int ix, int iy) const { return sample_count_[index(ix, iy)]; }

std::optional<double> MagneticMap::spread_uT(int ix, int iy) const {
  const std::size_t i = index(ix, iy);
  if (sample_count_[i] == 0) return std::nullopt;
  return spread_uT_[i];
}

std::optional<double> MagneticMap::field_sd_uT(int ix, int iy) const {
  const double sd = field_sd_uT_[index(ix, iy)];
  if (std::isnan(sd)) return std::nullopt;
  return sd;
}

void MagneticMap::set_field_sd(int ix, int iy, double sd_uT) {
  const std::size_t i = index(ix, iy);
  if (!valid_[i]) throw std::logic_error("MagneticMap::set_field_sd: cell has no field value");
  if (!(std::isfinite(sd_uT) && sd_uT >= 0)) throw std::invalid_argument("MagneticMap::set_field_sd: must be finite and >= 0");
  if (std::isnan(field_sd_uT_[i])) ++field_sd_cells_;
  field_sd_uT_[i] = sd_uT;
}

void MagneticMap::set_cell(int ix, int iy, const Eigen::Vector3d& B_n_uT, int sample_count, double spread_uT) {
  const std::size_t i = index(ix, iy);
  if (!B_n_uT.allFinite()) throw std::invalid_argument("MagneticMap::set_cell: field is not finite");
  if (sample_count < 0) throw std::invalid_argument("MagneticMap::set_cell: negative sample count");
  if (sample_count > 0 && !(std::isfinite(spread_uT) && spread_uT >= 0))
    throw std::invalid_argument("MagneticMap::set_cell: spread must be finite and >= 0");
  Eigen::Map<Eigen::Vector3d>(field_n_uT_.data() + kFieldComponents * i) = B_n_uT;
  valid_[i] = 1;
  grid_corner_bits_update(geometry_.nx, geometry_.ny, valid_.data(), corner_bits_.data(), ix, iy);
  sample_count_[i] = sample_count;
  spread_uT_[i] = sample_count > 0 ? spread_uT : 0.0;
  if (!std::isnan(field_sd_uT_[i])) --field_sd_cells_;
  field_sd_uT_[i] = std::numeric_limits<double>::quiet_NaN();
}

void MagneticMap::clear_cell(int ix, int iy) {
  const std::size_t i = index(ix, iy);
  Eigen::Map<Eigen::Vector3d>(field_n_uT_.data() + kFieldComponents * i).setZero();
  valid_[i] = 0;
  grid_corner_bits_update(geometry_.nx, geometry_.ny, valid_.data(), corner_bits_.data(), ix, iy);
  sample_count_[i] = 0;
  spread_uT_[i] = 0.0;
  if (!std::isnan(field_sd_uT_[i])) --field_sd_cells_;
  field_sd_uT_[i] = std::numeric_limits<double>::quiet_NaN();
}

// --- writing ---------------------------------------------------------------------------------

std::string format_map(const MagneticMap& map) {
  const GridGeometry<double>& g = map.geometry();
  check_geometry(g, "format_map");
  const MagneticMapMeta& m = map.meta;
  if (m.origin && !all_finite({m.origin->lat_deg, m.origin->lon_deg, m.origin->height_m}))
    throw std::invalid_argument("format_map: origin is not finite");
  if (!(std::isfinite(m.creation.interpolation_radius_m) && m.creation.interpolation_radius_m >= 0))
    throw std::invalid_argument("format_map: interpolation radius must be finite and >= 0");
  json provenance;
  try {
    provenance = json::parse(m.provenance_json);
  } catch (const json::exception& e) {
    throw std::invalid_argument(std::string("format_map: provenance is not valid JSON: ") + e.what());
  }
  if (!provenance.is_object()) throw std::invalid_argument("format_map: provenance must be a JSON object");
  json biases = json::array();
  for (const auto& b : m.biases) {
    if (!b.bias_b_uT.allFinite()) throw std::invalid_argument("format_map: bias of '" + b.recording + "' is not finite");
    biases.push_back({{"recording", b.recording}, {"bias_b_uT", {b.bias_b_uT.x(), b.bias_b_uT.y(), b.bias_b_uT.z()}}});
  }

  json field[kFieldComponents] = {json::array(), json::array(), json::array()};
  json count = json::array(), spread = json::array(), field_sd = json::array();
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const bool valid = map.valid(ix, iy);
      const Eigen::Vector3d B = valid ? map.field_n_uT(ix, iy) : Eigen::Vector3d::Zero();
      for (int k = kEast; k <= kUp; ++k) field[k].push_back(valid ? json(B[k]) : json(nullptr));
      count.push_back(map.sample_count(ix, iy));
      const auto s = map.spread_uT(ix, iy);
      spread.push_back(s ? json(*s) : json(nullptr));
      if (map.has_field_sd()) {
        const auto sd = map.field_sd_uT(ix, iy);
        field_sd.push_back(sd ? json(*sd) : json(nullptr));
      }
    }
  }

  json wifi;
  if (!m.wifi.empty()) {
    json aps = json::array(), fps = json::array();
    for (const std::uint64_t b : m.wifi.access_points) aps.push_back(io::format_bssid(b));
    for (const WifiFingerprint& f : m.wifi.fingerprints) {
      if (!f.p_n_m.allFinite()) throw std::invalid_argument("format_map: a Wi-Fi fingerprint's position is not finite");
      json rss = json::array();
      for (const auto& [ap, v] : f.rss_dBm) {
        if (ap >= m.wifi.access_points.size() || !std::isfinite(v))
          throw std::invalid_argument("format_map: a Wi-Fi fingerprint names no access point or is not finite");
        rss.push_back({ap, v});
      }
      fps.push_back({{"x_m", f.p_n_m.x()}, {"y_m", f.p_n_m.y()}, {"rss_dBm", rss}});
    }
    wifi = {{"access_points", aps}, {"fingerprints", fps}};
  }

  // Written by hand so that the header stays one key per line and each layer one line.
  const json grid = {{"x0_m", g.x0_m}, {"y0_m", g.y0_m}, {"cell_m", g.cell_m}, {"nx", g.nx}, {"ny", g.ny}};
  std::string out = "{\n";
  const auto key = [&out](const char* k, const json& v, bool last = false) {
    out += "  \"" + std::string(k) + "\": " + v.dump() + (last ? "\n" : ",\n");
  };
  key("format", kFormatName);
  key("format_version", kMapFormatVersion);
  key("frames", {{"navigation", kNavFrame}});
  key("floor", m.floor);
  key("origin", origin_json(m.origin));
  key("building", m.building);
  key("grid", grid);
  if (m.creation.field_model != kFieldModelCellMean && m.creation.field_model != kFieldModelGp)
    throw std::invalid_argument("format_map: unknown field model '" + m.creation.field_model + "'");
  json creation = {{"interpolation_radius_m", m.creation.interpolation_radius_m}};
  if (m.creation.field_model != kFieldModelCellMean) creation["field_model"] = m.creation.field_model;
  key("creation", creation);
  key("biases", biases);
  key("provenance", provenance);
  if (!wifi.is_null()) key("wifi", wifi);
  out += "  \"layers\": {\n";
  for (int k = kEast; k <= kUp; ++k) out += "    \"" + std::string(kLayerField[k]) + "\": " + field[k].dump() + ",\n";
  out += "    \"" + std::string(kLayerCount) + "\": " + count.dump() + ",\n";
  out += "    \"" + std::string(kLayerSpread) + "\": " + spread.dump() + (map.has_field_sd() ? ",\n" : "\n");
  if (map.has_field_sd()) out += "    \"" + std::string(kLayerFieldSd) + "\": " + field_sd.dump() + "\n";
  out += "  }\n}\n";
  return out;
}

void write_map(const MagneticMap& map, const fs::path& path, bool overwrite) {
  const std::string text = format_map(map);
  // Everything written must read back: the writer checks its output with the reader.
  parse_map(text, path.string());
  io::check_can_write(path, overwrite, io::OutputKind::kMap);
  io::write_file_atomic(path, text);
}

// --- reading ---------------------------------------------------------------------------------

MagneticMap parse_map(const std::string& text, const std::string& file) {
  json j;
  const std::vector<std::string> layer_names = {kLayerField[kEast], kLayerField[kNorth], kLayerField[kUp], kLayerCount,
                                                kLayerSpread, kLayerFieldSd};
  std::vector<Column> columns;
  try {
    j = io::detail::parse_json_columns(text, "layers", layer_names, &columns);
  } catch (const std::runtime_error& e) {
    // Parse again, only to find where: the path of the value at which parsing stopped.
    JsonPathTracker where;
    json::sax_parse(text, &where);
    fail(file, where.error_path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) fail(file, "", "expected a JSON object (an mfm map file)");
  // Identify the file before anything else, so that a foreign file says so.
  const auto fmt = j.find("format");
  if (fmt == j.end() || !fmt->is_string() || fmt->get<std::string>() != kFormatName)
    fail(file, "format", std::string("not an mfm map (expected \"format\": \"") + kFormatName + "\")");
  const json& ver = member(j, "format_version", "", file);
  if (!ver.is_number_integer()) fail(file, "format_version", "expected an integer");
  if (ver.get<long long>() != kMapFormatVersion)
    fail(file, "format_version",
         "version " + ver.dump() + " is not supported (this build reads version " + std::to_string(kMapFormatVersion) + ")");
  check_keys(j,
             {"format", "format_version", "frames", "floor", "origin", "building", "grid", "creation", "biases",
              "provenance", "layers"},
             "", file, {"wifi"});

  const json& frames = object_member(j, "frames", "", file);
  check_keys(frames, {"navigation"}, "frames", file);
  if (string_member(frames, "navigation", "frames", file) != kNavFrame)
    fail(file, "frames.navigation", std::string("unsupported frame (this build reads \"") + kNavFrame + "\")");

  // Grid first: the map's storage is sized by it.
  const json& grid = object_member(j, "grid", "", file);
  check_keys(grid, {"x0_m", "y0_m", "cell_m", "nx", "ny"}, "grid", file);
  GridGeometry<double> g;
  g.x0_m = number_member(grid, "x0_m", "grid", file);
  g.y0_m = number_member(grid, "y0_m", "grid", file);
  g.cell_m = number_member(grid, "cell_m", "grid", file);
  if (!(g.cell_m > 0)) fail(file, "grid.cell_m", "cell size must be positive");
  g.nx = static_cast<int>(as_integer(grid["nx"], 1, kMaxCells, "grid.nx", file));
  g.ny = static_cast<int>(as_integer(grid["ny"], 1, kMaxCells, "grid.ny", file));
  if (static_cast<long long>(g.nx) * g.ny > kMaxCells)
    fail(file, "grid", "nx * ny = " + std::to_string(static_cast<long long>(g.nx) * g.ny) + " cells is too many");
  // The layers must hold nx * ny entries each; checked before the grid is allocated, so that a
  // header asking for many more cells than the file holds costs nothing.
  const json& layers = object_member(j, "layers", "", file);
  check_keys(layers, {kLayerField[kEast], kLayerField[kNorth], kLayerField[kUp], kLayerCount, kLayerSpread}, "layers",
             file, {kLayerFieldSd});
  const auto cells = static_cast<std::size_t>(g.cell_count());
  const Column* field[kFieldComponents];
  for (int k = kEast; k <= kUp; ++k) field[k] = &layer(layers, kLayerField[k], columns[static_cast<std::size_t>(k)], cells, file);
  const Column& count = layer(layers, kLayerCount, columns[3], cells, file);
  const Column& spread = layer(layers, kLayerSpread, columns[4], cells, file);
  const Column* field_sd = layers.contains(kLayerFieldSd) ? &layer(layers, kLayerFieldSd, columns[5], cells, file) : nullptr;
  MagneticMap map(g);
  MagneticMapMeta& meta = map.meta;

  meta.floor = static_cast<int>(as_integer(member(j, "floor", "", file), INT_MIN, INT_MAX, "floor", file));
  const json& origin = j["origin"];
  if (!origin.is_null()) {
    if (!origin.is_object()) fail(file, "origin", "expected an object or null");
    check_keys(origin, {"lat_deg", "lon_deg", "height_m"}, "origin", file);
    io::GeodeticOrigin o{number_member(origin, "lat_deg", "origin", file),
                         number_member(origin, "lon_deg", "origin", file),
                         number_member(origin, "height_m", "origin", file)};
    if (std::abs(o.lat_deg) > 90) fail(file, "origin.lat_deg", "latitude outside [-90, 90]");
    if (std::abs(o.lon_deg) > 180) fail(file, "origin.lon_deg", "longitude outside [-180, 180]");
    meta.origin = o;
  }
  meta.building = string_member(j, "building", "", file);

  const json& creation = object_member(j, "creation", "", file);
  check_keys(creation, {"interpolation_radius_m"}, "creation", file, {"field_model"});
  meta.creation.interpolation_radius_m = number_member(creation, "interpolation_radius_m", "creation", file);
  if (creation.contains("field_model")) {
    meta.creation.field_model = string_member(creation, "field_model", "creation", file);
    if (meta.creation.field_model != kFieldModelCellMean && meta.creation.field_model != kFieldModelGp)
      fail(file, "creation.field_model", std::string("expected \"") + kFieldModelCellMean + "\" or \"" + kFieldModelGp + "\"");
  }
  if (meta.creation.interpolation_radius_m < 0)
    fail(file, "creation.interpolation_radius_m", "must be >= 0");

  const json& biases = member(j, "biases", "", file);
  if (!biases.is_array()) fail(file, "biases", "expected an array");
  for (std::size_t i = 0; i < biases.size(); ++i) {
    const std::string path = at_index("biases", i);
    const json& b = biases[i];
    if (!b.is_object()) fail(file, path, "expected an object");
    check_keys(b, {"recording", "bias_b_uT"}, path, file);
    MagnetometerBias bias;
    bias.recording = string_member(b, "recording", path, file);
    const json& v = b["bias_b_uT"];
    const std::string vpath = join(path, "bias_b_uT");
    if (!v.is_array() || v.size() != static_cast<std::size_t>(kFieldComponents))
      fail(file, vpath, "expected an array of 3 numbers (x, y, z in the body frame, uT)");
    for (int k = 0; k < kFieldComponents; ++k)
      bias.bias_b_uT[k] = as_number(v[static_cast<std::size_t>(k)], at_index(vpath, static_cast<std::size_t>(k)), file);
    meta.biases.push_back(bias);
  }

  const json& provenance = object_member(j, "provenance", "", file);
  meta.provenance_json = provenance.dump();

  if (j.contains("wifi")) {
    const json& wifi = object_member(j, "wifi", "", file);
    check_keys(wifi, {"access_points", "fingerprints"}, "wifi", file);
    const json& aps = wifi["access_points"];
    if (!aps.is_array()) fail(file, "wifi.access_points", "expected an array of BSSIDs");
    std::unordered_set<std::uint64_t> seen;
    for (std::size_t i = 0; i < aps.size(); ++i) {
      const std::string path = at_index("wifi.access_points", i);
      if (!aps[i].is_string()) fail(file, path, "expected a BSSID string");
      const auto b = io::parse_bssid(aps[i].get<std::string>());
      if (!b) fail(file, path, "expected six hex pairs separated by ':'");
      if (!seen.insert(*b).second) fail(file, path, "access point listed twice");
      meta.wifi.access_points.push_back(*b);
    }
    const json& fps = wifi["fingerprints"];
    if (!fps.is_array()) fail(file, "wifi.fingerprints", "expected an array");
    for (std::size_t i = 0; i < fps.size(); ++i) {
      const std::string path = at_index("wifi.fingerprints", i);
      const json& f = fps[i];
      if (!f.is_object()) fail(file, path, "expected an object");
      check_keys(f, {"x_m", "y_m", "rss_dBm"}, path, file);
      WifiFingerprint fp;
      fp.p_n_m = {number_member(f, "x_m", path, file), number_member(f, "y_m", path, file)};
      const json& rss = f["rss_dBm"];
      const std::string rpath = join(path, "rss_dBm");
      if (!rss.is_array()) fail(file, rpath, "expected an array of [access point index, RSS dBm] pairs");
      for (std::size_t r = 0; r < rss.size(); ++r) {
        const std::string epath = at_index(rpath, r);
        if (!rss[r].is_array() || rss[r].size() != 2) fail(file, epath, "expected [access point index, RSS dBm]");
        const auto ap = static_cast<std::uint32_t>(
            as_integer(rss[r][0], 0, static_cast<long long>(meta.wifi.access_points.size()) - 1, at_index(epath, 0), file));
        if (!fp.rss_dBm.empty() && ap <= fp.rss_dBm.back().first)
          fail(file, at_index(epath, 0), "access point indices must increase within a fingerprint");
        const double v = as_number(rss[r][1], at_index(epath, 1), file);
        if (v < io::kMinWifiRssDbm || v > io::kMaxWifiRssDbm) fail(file, at_index(epath, 1), "RSS outside [-150, 20] dBm");
        fp.rss_dBm.emplace_back(ap, v);
      }
      meta.wifi.fingerprints.push_back(std::move(fp));
    }
  }

  const std::string field_path[kFieldComponents] = {join("layers", kLayerField[kEast]),
                                                    join("layers", kLayerField[kNorth]),
                                                    join("layers", kLayerField[kUp])};
  const std::string count_path = join("layers", kLayerCount), spread_path = join("layers", kLayerSpread);
  const std::string field_sd_path = join("layers", kLayerFieldSd);

  for (std::size_t i = 0; i < cells; ++i) {
    // A cell is valid if its east component has a value; the other components must agree.
    using Kind = io::detail::JsonScalar::Kind;
    const bool valid = (*field[kEast])[i].kind != Kind::kNull;
    Eigen::Vector3d B = Eigen::Vector3d::Zero();
    for (int k = kEast; k <= kUp; ++k) {
      const io::detail::JsonScalar& v = (*field[k])[i];
      if ((v.kind == Kind::kNull) != !valid)
        fail(file, at_index(field_path[k], i),
             valid ? "null in a valid cell (" + at_index(field_path[kEast], i) + " has a value)"
                   : "value in an invalid cell (" + at_index(field_path[kEast], i) + " is null)");
      if (valid) B[k] = number_at(v, field_path[k], i, file);
    }
    const int n = count_at(count[i], count_path, i, file);
    if (!valid && n != 0) fail(file, at_index(count_path, i), "nonzero sample count in an invalid cell");
    const io::detail::JsonScalar& s = spread[i];
    double spread_uT = 0;
    if (n == 0) {
      if (s.kind != Kind::kNull) fail(file, at_index(spread_path, i), "expected null (the cell has no samples)");
    } else {
      if (s.kind == Kind::kNull) fail(file, at_index(spread_path, i), "missing (null) in a cell with samples");
      spread_uT = number_at(s, spread_path, i, file);
      if (spread_uT < 0) fail(file, at_index(spread_path, i), "spread must be >= 0");
    }
    const int ix = static_cast<int>(i % static_cast<std::size_t>(g.nx));
    const int iy = static_cast<int>(i / static_cast<std::size_t>(g.nx));
    if (valid) map.set_cell(ix, iy, B, n, spread_uT);
    if (field_sd && (*field_sd)[i].kind != Kind::kNull) {
      if (!valid) fail(file, at_index(field_sd_path, i), "value in an invalid cell");
      const double sd = number_at((*field_sd)[i], field_sd_path, i, file);
      if (sd < 0) fail(file, at_index(field_sd_path, i), "standard deviation must be >= 0");
      map.set_field_sd(ix, iy, sd);
    }
  }
  return map;
}

MagneticMap read_map(const fs::path& path) {
  const std::string label = path.string();
  return parse_map(io::read_text_file(path), label);
}

// --- sampling a field ------------------------------------------------------------------------

MagneticMap sample_map_from_field(const GridGeometry<double>& geometry, const FieldFunction& field_n_uT) {
  check_geometry(geometry, "sample_map_from_field");
  if (!field_n_uT) throw std::invalid_argument("sample_map_from_field: no field function");
  MagneticMap map(geometry);
  for (int iy = 0; iy < geometry.ny; ++iy) {
    for (int ix = 0; ix < geometry.nx; ++ix) {
      const Eigen::Vector3d B = field_n_uT(geometry.cell_centre_m(ix, iy));
      if (B.allFinite()) map.set_cell(ix, iy, B);
    }
  }
  return map;
}

}  // namespace mfm::map
