#include "mfm/io/search_dump.hpp"

#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"
#include "json_text.hpp"

namespace mfm::io {

namespace {

using json = nlohmann::json;
constexpr const char* kFormat = "mfm-search-dump";
constexpr int kVersion = 1;

/// Every MatchParams field but `differential` (an enum, handled apart), by name: the one list
/// the writer and the reader share. f(name, field) for each.
template <class Params, class F>
void for_each_param(Params& p, F&& f) {
  f("k_sigma", p.k_sigma);
  f("min_halfwidth_m", p.min_halfwidth_m);
  f("max_halfwidth_m", p.max_halfwidth_m);
  f("translation_step_m", p.translation_step_m);
  f("min_rotation_halfwidth_rad", p.min_rotation_halfwidth_rad);
  f("max_rotation_halfwidth_rad", p.max_rotation_halfwidth_rad);
  f("rotation_step_rad", p.rotation_step_rad);
  f("dtw_band_fraction", p.dtw_band_fraction);
  f("min_valid_fraction", p.min_valid_fraction);
  f("min_points", p.min_points);
  f("early_abandon", p.early_abandon);
  f("batched_dtw", p.batched_dtw);
  f("cell_aligned", p.cell_aligned);
  f("prefilter", p.prefilter);
  f("gn_max_iterations", p.gn_max_iterations);
  f("refine_scale", p.refine_scale);
  f("max_scale_change", p.max_scale_change);
  f("gn_step_tol_m", p.gn_step_tol_m);
  f("gn_step_tol_rad", p.gn_step_tol_rad);
  f("sigma0_floor_uT", p.sigma0_floor_uT);
  f("min_information", p.min_information);
  f("unobservable_variance", p.unobservable_variance);
}

json params_json(const MatchParams<double>& p) {
  json j = {{"differential", static_cast<int>(p.differential)}};
  for_each_param(p, [&](const char* name, const auto& v) { j[name] = v; });
  return j;
}

MatchParams<double> params_from(const json& j) {
  MatchParams<double> p;
  p.differential = static_cast<MagDifferentialMode>(j.at("differential").get<int>());
  for_each_param(p, [&](const char* name, auto& v) { v = j.at(name).get<std::decay_t<decltype(v)>>(); });
  return p;
}

}  // namespace

void write_search_dump(const SearchDump& dump, const std::filesystem::path& path, bool overwrite) {
  check_can_write(path, overwrite, OutputKind::kSearchDump);
  json searches = json::array();
  for (const RecordedSearch& s : dump.searches) {
    json points = json::array();
    for (const MagProfilePoint<double>& q : s.points) {
      json row = {q.p_xy_m.x(), q.p_xy_m.y()};
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) row.push_back(q.C_b_n(r, c));
      for (int c = 0; c < 3; ++c) row.push_back(q.m_b_uT[c]);
      row.push_back(q.t_begin_s);
      row.push_back(q.t_end_s);
      row.push_back(q.t_mid_s);
      row.push_back(q.sample_count);
      points.push_back(std::move(row));
    }
    const Eigen::Matrix2d& P = s.P_search_xy_m2;
    searches.push_back({{"t_s", s.t_s},
                        {"P_search_xy_m2", {P(0, 0), P(0, 1), P(1, 0), P(1, 1)}},
                        {"heading_sigma_rad", s.heading_sigma_rad},
                        {"points", std::move(points)}});
  }
  const json j = {{"format", kFormat},
                  {"format_version", kVersion},
                  {"recording", dump.recording},
                  {"map", dump.map_file},
                  {"params", params_json(dump.params)},
                  {"searches", std::move(searches)}};
  write_file_atomic(path, j.dump() + "\n");
}

SearchDump read_search_dump(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string text = read_text_file(path);
  SearchDump d;
  std::string field;
  try {
    const json j = detail::parse_json(text);
    field = "format";
    if (j.at("format").get<std::string>() != kFormat) throw InputError(file, 0, field, "not an mfm search dump");
    field = "format_version";
    if (j.at("format_version").get<int>() != kVersion)
      throw InputError(file, 0, field, "version not supported (this build reads version 1)");
    field = "recording";
    d.recording = j.at("recording").get<std::string>();
    field = "map";
    d.map_file = j.at("map").get<std::string>();
    field = "params";
    d.params = params_from(j.at("params"));
    const json& searches = j.at("searches");
    for (std::size_t i = 0; i < searches.size(); ++i) {
      field = "searches[" + std::to_string(i) + "]";
      const json& s = searches.at(i);
      RecordedSearch r;
      r.t_s = s.at("t_s").get<double>();
      const json& P = s.at("P_search_xy_m2");
      r.P_search_xy_m2 << P.at(0).get<double>(), P.at(1).get<double>(), P.at(2).get<double>(), P.at(3).get<double>();
      r.heading_sigma_rad = s.at("heading_sigma_rad").get<double>();
      for (const json& row : s.at("points")) {
        if (row.size() != 18) throw InputError(file, 0, field + ".points", "expected 18 numbers per point");
        MagProfilePoint<double> q;
        q.p_xy_m << row[0].get<double>(), row[1].get<double>();
        for (int a = 0; a < 3; ++a)
          for (int c = 0; c < 3; ++c) q.C_b_n(a, c) = row[static_cast<std::size_t>(2 + 3 * a + c)].get<double>();
        for (int c = 0; c < 3; ++c) q.m_b_uT[c] = row[static_cast<std::size_t>(11 + c)].get<double>();
        q.t_begin_s = row[14].get<double>();
        q.t_end_s = row[15].get<double>();
        q.t_mid_s = row[16].get<double>();
        q.sample_count = row[17].get<int>();
        r.points.push_back(q);
      }
      d.searches.push_back(std::move(r));
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {  // nlohmann's type and range errors, or parse_json's message
    throw InputError(file, 0, field, "not a valid search dump (" + detail::json_message(e) + ")");
  }
  return d;
}

}  // namespace mfm::io
