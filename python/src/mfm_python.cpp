/// @file python/src/mfm_python.cpp
/// mfm._mfm: the Python module (pybind11) over mfm::mfm. It converts and forwards only: recordings
/// and maps are read, built and located by the library's own functions (io/recording.hpp,
/// map/build_map.hpp, match/mfm_run.hpp, eval/), with the command-line tools' defaults; their
/// arrays come out as NumPy arrays (copies). The library's errors arrive as Python exceptions:
/// mfm.InputError (a ValueError: a bad file, named with its line and field), ValueError (bad
/// options), RuntimeError (everything else).

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mfm/eval/map_diff.hpp"
#include "mfm/eval/stats.hpp"
#include "mfm/eval/trajectory_eval.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/error.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/track_files.hpp"
#include "mfm/map/build_map.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/match/mfm_run.hpp"
#include "mfm/sim/scenario.hpp"
#include "mfm/version.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;
using Array = py::array_t<double>;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// An n x cols array of doubles, filled row by row by `row(i, out)`.
template <class Fill>
Array table(std::size_t n, std::size_t cols, Fill row) {
  Array a({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(cols)});
  auto m = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < n; ++i) row(i, &m(static_cast<py::ssize_t>(i), 0));
  return a;
}

Array vec3_table(const std::vector<mfm::io::Vec3Sample>& s) {
  return table(s.size(), 4, [&](std::size_t i, double* r) {
    r[0] = s[i].t_s;
    for (int k = 0; k < 3; ++k) r[1 + k] = s[i].v[k];
  });
}

Array pose_table(const std::vector<mfm::io::PoseSample>& s) {
  return table(s.size(), 8, [&](std::size_t i, double* r) {
    r[0] = s[i].t_s;
    for (int k = 0; k < 3; ++k) r[1 + k] = s[i].p_n_m[k];
    r[4] = s[i].q_b_n.w(), r[5] = s[i].q_b_n.x(), r[6] = s[i].q_b_n.y(), r[7] = s[i].q_b_n.z();
  });
}

/// A (ny, nx) grid of per-cell values (row iy north of row iy - 1), NaN where `value` has none.
template <class Value>
Array grid(const mfm::map::MagneticMap& m, Value value) {
  const auto& g = m.geometry();
  Array a({g.ny, g.nx});
  auto v = a.mutable_unchecked<2>();
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) v(iy, ix) = value(ix, iy);
  return a;
}

/// The trajectory of a located walk's result dict (its "t_s" and "xy_m").
mfm::io::Trajectory trajectory_of_result(const py::dict& result) {
  const auto t = py::cast<Array>(result["t_s"]);
  const auto xy = py::cast<Array>(result["xy_m"]);
  if (t.ndim() != 1 || xy.ndim() != 2 || xy.shape(1) != 2 || xy.shape(0) != t.shape(0))
    throw std::invalid_argument("a trajectory needs t_s (n) and xy_m (n x 2)");
  mfm::io::Trajectory traj;
  const auto tv = t.unchecked<1>();
  const auto pv = xy.unchecked<2>();
  for (py::ssize_t i = 0; i < t.shape(0); ++i) {
    if (i > 0 && !(tv(i) > tv(i - 1))) throw std::invalid_argument("a trajectory's t_s must increase strictly");
    traj.t_s.push_back(tv(i));
    traj.p_n_m.emplace_back(pv(i, 0), pv(i, 1));
  }
  return traj;
}

Array column(const std::vector<double>& v) {
  return Array(std::vector<py::ssize_t>{static_cast<py::ssize_t>(v.size())}, v.data());
}

py::dict stats_dict(const mfm::eval::ErrorStats& s) {
  py::dict out;
  out["n"] = s.n, out["mean"] = s.mean, out["rms"] = s.rms, out["p68"] = s.p68, out["p95"] = s.p95, out["max"] = s.max;
  return out;
}

/// The tools' all-or-nothing outputs (io/text_file.hpp) for Python's command line (mfm/cli.py):
/// leaving its `with` block without commit() discards every temporary.
struct PyOutputSet {
  std::unique_ptr<mfm::io::OutputSet> set;
  mfm::io::OutputSet& live() {
    if (!set) throw std::runtime_error("OutputSet: used after its with block");
    return *set;
  }
};

mfm::io::OutputKind parse_output_kind(const std::string& kind) {
  if (kind == "png") return mfm::io::OutputKind::kPng;
  if (kind == "map") return mfm::io::OutputKind::kMap;
  if (kind == "track-csv") return mfm::io::OutputKind::kTrackCsv;
  throw std::invalid_argument("output kind '" + kind + "': give png, map or track-csv");
}

mfm::pdr::HeadingSource parse_heading_source(const std::string& s) {
  if (s == "auto") return mfm::pdr::HeadingSource::Auto;
  if (s == "orientation") return mfm::pdr::HeadingSource::Orientation;
  if (s == "magnetometer") return mfm::pdr::HeadingSource::Magnetometer;
  if (s == "none") return mfm::pdr::HeadingSource::None;
  throw std::invalid_argument("heading_source '" + s + "': give auto, orientation, magnetometer or none");
}

/// mfm_locate's run (apps/mfm_locate.cpp) with its defaults: the result as a dict of arrays.
py::dict locate(const mfm::io::Recording& rec, const mfm::map::MagneticMap* map, const std::string& mode,
                const std::optional<std::vector<double>>& init, std::optional<double> init_time, double init_sigma_m,
                double heading_sigma_deg, const std::string& heading_source, double heading_prior_sigma_deg,
                bool wifi, int hypotheses, int threads) {
  mfm::match::MfmRunOptions mo;
  mo.locator.mode = mfm::match::parse_locate_mode(mode);
  if (mo.locator.mode != mfm::LocateMode::kPdr && map == nullptr)
    throw std::invalid_argument("mode '" + mode + "' needs a map (or mode='pdr')");
  auto& o = mo.start;
  if (init) {
    if (init->size() != 2 && init->size() != 3) throw std::invalid_argument("init: give (x, y) or (x, y, heading_deg)");
    for (double v : *init)
      if (!std::isfinite(v)) throw std::invalid_argument("init: the values must be finite");
    o.start_xy_m = Eigen::Vector2d((*init)[0], (*init)[1]);
    if (init->size() == 3) o.start_heading_rad = mfm::compass_from_enu_yaw((*init)[2] * mfm::kDegToRad<double>);
  } else if (mo.locator.mode != mfm::LocateMode::kPdr) {
    o.position_known = false;
  }
  if (!(init_sigma_m >= 0) || !(heading_sigma_deg >= 0) || !(heading_prior_sigma_deg >= 0))
    throw std::invalid_argument("the sigmas must be non-negative");
  o.start_time_s = init_time;
  o.start_sigma_m = init_sigma_m;
  o.start_heading_sigma_rad = heading_sigma_deg * mfm::kDegToRad<double>;
  o.heading_prior_sigma_rad = heading_prior_sigma_deg * mfm::kDegToRad<double>;
  o.heading_source = parse_heading_source(heading_source);
  mo.wifi = wifi;
  mo.hypotheses = hypotheses;
  mo.threads = threads;

  mfm::match::MfmRunResult res;
  {
    py::gil_scoped_release release;  // the run does not touch Python objects
    res = mfm::match::run_mfm(rec, map, mo);
  }
  const auto& e = res.track.epochs;
  const auto n = static_cast<py::ssize_t>(e.size());
  Array t(std::vector<py::ssize_t>{n}), xy(std::vector<py::ssize_t>{n, 2}), heading(std::vector<py::ssize_t>{n}),
      sigma(std::vector<py::ssize_t>{n}), scale(std::vector<py::ssize_t>{n}), walked(std::vector<py::ssize_t>{n});
  py::array_t<bool> converged(std::vector<py::ssize_t>{n});
  py::array_t<int> hyp(std::vector<py::ssize_t>{n}), clusters(std::vector<py::ssize_t>{n});
  auto tv = t.mutable_unchecked<1>(), hv = heading.mutable_unchecked<1>(), sv = sigma.mutable_unchecked<1>(),
       kv = scale.mutable_unchecked<1>(), wv = walked.mutable_unchecked<1>();
  auto pv = xy.mutable_unchecked<2>();
  auto cv = converged.mutable_unchecked<1>();
  auto nv = hyp.mutable_unchecked<1>(), lv = clusters.mutable_unchecked<1>();
  py::list match, motion;
  for (py::ssize_t k = 0; k < n; ++k) {
    const auto& ep = e[static_cast<std::size_t>(k)];
    tv(k) = ep.t_s;
    pv(k, 0) = ep.p_n_m.x();
    pv(k, 1) = ep.p_n_m.y();
    hv(k) = std::isfinite(ep.heading_rad) ? mfm::compass_from_enu_yaw(ep.heading_rad) * mfm::kRadToDeg<double> : kNaN;
    sv(k) = ep.sigma_m;
    kv(k) = ep.step_scale;
    wv(k) = ep.walked_m;
    cv(k) = ep.converged;
    nv(k) = ep.hypotheses;
    lv(k) = ep.clusters;
    match.append(mfm::io::match_state_name(ep.match));
    motion.append(mfm::io::motion_name(ep.motion));
  }
  py::dict out;
  out["mode"] = mfm::match::locate_mode_name(mo.locator.mode);
  out["t_s"] = t;
  out["xy_m"] = xy;
  out["heading_deg"] = heading;  // compass, clockwise from north
  out["sigma_m"] = sigma;
  out["step_scale"] = scale;
  out["walked_m"] = walked;
  out["converged"] = converged;
  out["hypotheses"] = hyp;
  out["clusters"] = clusters;
  out["match"] = match;
  out["motion"] = motion;
  out["start_time_s"] = res.track.start_time_s;
  out["start_heading_deg"] = mfm::compass_from_enu_yaw(res.track.start_heading_rad) * mfm::kRadToDeg<double>;
  out["heading_source"] = res.track.heading_source;
  out["steps"] = res.track.counters.steps;
  out["attempts"] = res.counters.attempts;
  out["fixes"] = res.counters.fixes;
  out["start_hypotheses"] = res.hypotheses;
  out["converged_at_s"] = res.converged_at_s;
  out["wifi_start"] = res.wifi_fix ? py::object(py::make_tuple(res.wifi_fix->p_n_m.x(), res.wifi_fix->p_n_m.y()))
                                   : py::object(py::none());
  return out;
}

mfm::map::MagneticMap build_map(const std::vector<fs::path>& recordings, double cell_m, double radius_m,
                                const std::string& bias, const std::string& poses, std::optional<double> vertical_uT,
                                int floor, const std::string& field_model, bool wifi) {
  mfm::map::BuildMapOptions b;  // mfm_map build's defaults (apps/mfm_map.cpp)
  b.raster.cell_m = cell_m;
  b.raster.interpolation_radius_m = radius_m;
  b.raster.floor = floor;
  b.field_model = field_model;
  b.poses.source = mfm::map::parse_pose_source(poses);
  if (bias == "calibrate") b.bias = mfm::map::BiasMode::kCalibrate;
  else if (bias == "overlap") b.bias = mfm::map::BiasMode::kOverlap;
  else if (bias == "zero") b.bias = mfm::map::BiasMode::kZero;
  else throw std::invalid_argument("bias '" + bias + "': give calibrate, overlap or zero");
  if (vertical_uT) {
    b.bias_options.calibration.reference = mfm::MagReference::kVertical;
    b.bias_options.calibration.vertical_n_uT = *vertical_uT;
  }
  b.wifi_fingerprints = wifi;
  b.tool = std::string("mfm (Python) ") + mfm::kVersionString;
  std::vector<mfm::map::SurveyRecording> surveys;
  for (const auto& p : recordings) {
    const fs::path clean = p.filename().empty() ? p.parent_path() : p;
    surveys.push_back({clean.filename().string(), mfm::io::read_recording(p)});
  }
  py::gil_scoped_release release;
  return mfm::map::build_map(surveys, b);
}

}  // namespace

PYBIND11_MODULE(_mfm, m) {
  m.doc() = "mfm: indoor positioning by magnetic field matching (the C++ library's Python module)";
  m.attr("__version__") = mfm::kVersionString;
  py::register_exception<mfm::io::InputError>(m, "InputError", PyExc_ValueError);

  py::class_<mfm::io::Recording>(m, "Recording", "A recording directory (docs/formats.md), read by read_recording")
      .def_property_readonly("acc", [](const mfm::io::Recording& r) { return vec3_table(r.acc_mps2); },
                             "accelerometer: t_s, x, y, z [m/s^2] (n x 4)")
      .def_property_readonly("gyro", [](const mfm::io::Recording& r) { return vec3_table(r.gyro_radps); },
                             "gyroscope: t_s, x, y, z [rad/s] (n x 4)")
      .def_property_readonly("mag", [](const mfm::io::Recording& r) { return vec3_table(r.mag_uT); },
                             "magnetometer as recorded: t_s, x, y, z [uT] (n x 4)")
      .def_property_readonly("landmarks", [](const mfm::io::Recording& r) {
            const auto& l = r.landmarks;
            return table(l.size(), 4, [&](std::size_t i, double* row) {
              row[0] = l[i].t_s, row[1] = l[i].p_n_m.x(), row[2] = l[i].p_n_m.y(), row[3] = l[i].floor;
            });
          }, "landmarks: t_s, x, y [m], floor (n x 4)")
      .def_property_readonly("truth", [](const mfm::io::Recording& r) { return pose_table(r.truth); },
                             "simulation truth: t_s, x, y, z [m], qw, qx, qy, qz (q_b_n) (n x 8)")
      .def_property_readonly("device", [](const mfm::io::Recording& r) { return r.meta.device.model; })
      .def("__repr__", [](const mfm::io::Recording& r) {
        return "<mfm.Recording " + r.meta.device.model + ": " + std::to_string(r.acc_mps2.size()) + " acc, " +
               std::to_string(r.mag_uT.size()) + " mag, " + std::to_string(r.landmarks.size()) + " landmarks>";
      });

  py::class_<mfm::map::MagneticMap>(m, "Map", "A magnetic grid map (docs/formats.md), read by read_map or made by build_map")
      .def_property_readonly("nx", [](const mfm::map::MagneticMap& a) { return a.geometry().nx; })
      .def_property_readonly("ny", [](const mfm::map::MagneticMap& a) { return a.geometry().ny; })
      .def_property_readonly("cell_m", [](const mfm::map::MagneticMap& a) { return a.geometry().cell_m; })
      .def_property_readonly("floor", [](const mfm::map::MagneticMap& a) { return a.meta.floor; })
      .def_property_readonly("extent", [](const mfm::map::MagneticMap& a) {
            const auto& g = a.geometry();
            const double h = 0.5 * g.cell_m;
            return py::make_tuple(g.x0_m - h, g.x0_m - h + g.nx * g.cell_m, g.y0_m - h, g.y0_m - h + g.ny * g.cell_m);
          }, "(x_min, x_max, y_min, y_max) of the cells' squares [m], as matplotlib's imshow(extent=...) takes it")
      .def_property_readonly("field_n_uT", [](const mfm::map::MagneticMap& a) {
            const auto& g = a.geometry();
            Array f({g.ny, g.nx, 3});
            auto v = f.mutable_unchecked<3>();
            for (int iy = 0; iy < g.ny; ++iy)
              for (int ix = 0; ix < g.nx; ++ix) {
                const bool ok = a.valid(ix, iy);
                const Eigen::Vector3d b = ok ? a.field_n_uT(ix, iy) : Eigen::Vector3d::Constant(kNaN);
                for (int k = 0; k < 3; ++k) v(iy, ix, k) = b[k];
              }
            return f;
          }, "the field (east, north, up) [uT] per cell, (ny, nx, 3), row 0 the southmost; NaN off the map")
      .def_property_readonly("valid", [](const mfm::map::MagneticMap& a) {
            return grid(a, [&](int ix, int iy) { return a.valid(ix, iy) ? 1.0 : 0.0; }).attr("astype")("bool");
          }, "cells with a value, (ny, nx)")
      .def_property_readonly("sample_count", [](const mfm::map::MagneticMap& a) {
            return grid(a, [&](int ix, int iy) { return double(a.sample_count(ix, iy)); });
          }, "survey samples per cell (0: interpolated or empty), (ny, nx)")
      .def_property_readonly("field_sd_uT", [](const mfm::map::MagneticMap& a) {
            return grid(a, [&](int ix, int iy) { return a.field_sd_uT(ix, iy).value_or(kNaN); });
          }, "the field model's predictive standard deviation [uT] (the GP map's; NaN where none), (ny, nx)")
      .def("write", [](const mfm::map::MagneticMap& a, const fs::path& path, bool overwrite) {
            mfm::map::write_map(a, path, overwrite);
          }, py::arg("path"), py::arg("overwrite") = false, "writes the map file (atomic; an existing file only with overwrite)")
      .def("__repr__", [](const mfm::map::MagneticMap& a) {
        const auto& g = a.geometry();
        return "<mfm.Map floor " + std::to_string(a.meta.floor) + ": " + std::to_string(g.nx) + " x " +
               std::to_string(g.ny) + " cells of " + std::to_string(g.cell_m) + " m, " +
               std::to_string(a.valid_cell_count()) + " valid>";
      });

  py::class_<PyOutputSet>(m, "OutputSet",
                          "A command's outputs, written all or nothing, as the C++ tools write theirs: "
                          "with OutputSet(force, inputs) as out: out.declare(path, 'png'); ...; "
                          "out.stage(path, lambda tmp: ...); out.commit()")
      .def(py::init([](bool force, const std::vector<fs::path>& inputs) {
             return PyOutputSet{std::make_unique<mfm::io::OutputSet>(force, inputs)};
           }), py::arg("force"), py::arg("inputs"))
      .def("declare", [](PyOutputSet& s, const fs::path& path, const std::string& kind) {
             s.live().declare(path, parse_output_kind(kind));
           }, py::arg("path"), py::arg("kind"),
           "refuses an input, an existing path without force, or one not of this kind")
      .def("stage", [](PyOutputSet& s, const fs::path& path, const py::function& write) {
             s.live().stage(path, [&](const fs::path& tmp) { write(tmp.string()); });
           }, py::arg("path"), py::arg("write"), "write(tmp) writes the output into a temporary beside it")
      .def("commit", [](PyOutputSet& s) { s.live().commit(); }, "moves every staged output into place")
      .def("__enter__", [](PyOutputSet& s) -> PyOutputSet& { return s; }, py::return_value_policy::reference)
      .def("__exit__", [](PyOutputSet& s, const py::args&) {
        s.set.reset();  // not committed: the temporaries are removed
        return false;
      });

  m.def("read_recording", &mfm::io::read_recording, py::arg("path"), "Reads and checks a recording directory");
  m.def("read_map", &mfm::map::read_map, py::arg("path"), "Reads and checks a map file");
  m.def("build_map", &build_map, py::arg("recordings"), py::kw_only(), py::arg("cell_m") = mfm::map::RasterOptions{}.cell_m,
        py::arg("radius_m") = mfm::map::RasterOptions{}.interpolation_radius_m, py::arg("bias") = "calibrate",
        py::arg("poses") = "auto", py::arg("vertical_uT") = py::none(), py::arg("floor") = 0,
        py::arg("field_model") = mfm::map::kFieldModelCellMean, py::arg("wifi") = true,
        "Builds a floor's map from survey recording directories, as `mfm_map build` (same options and defaults)");
  m.def("locate", &locate, py::arg("recording"), py::arg("map") = nullptr, py::kw_only(), py::arg("mode") = "amfm-pdr",
        py::arg("init") = py::none(), py::arg("init_time") = py::none(), py::arg("init_sigma_m") = 1.0,
        py::arg("heading_sigma_deg") = 5.0, py::arg("heading_source") = "auto", py::arg("heading_prior_sigma_deg") = 20.0,
        py::arg("wifi") = true, py::arg("hypotheses") = 0, py::arg("threads") = 0,
        "Locates a recording on a map, as `mfm_locate` (same options and defaults): init (x, y) or (x, y, "
        "heading_deg compass); without it the matching modes start from Wi-Fi or the whole map. Returns a dict of "
        "per-epoch arrays (t_s, xy_m, heading_deg, sigma_m, ...) and the run's summary.");
  m.def("position_errors", [](const py::dict& result, const mfm::io::Recording& rec, const std::string& reference,
                              double start_s, const std::string& recording_label, const std::string& trajectory_label) {
        std::string used;
        const auto e = mfm::eval::errors_vs_reference(trajectory_of_result(result), rec, reference, start_s,
                                                      recording_label, trajectory_label, &used);
        py::dict out;
        out["reference"] = used;
        out["t_s"] = column(e.t_s);
        out["error_m"] = column(e.error_m);
        return out;
      }, py::arg("result"), py::arg("recording"), py::arg("reference") = "auto", py::arg("start_s") = -1e300,
      py::arg("recording_label") = "the recording", py::arg("trajectory_label") = "the trajectory",
      "Horizontal errors of a located walk (locate's dict) at the recording's truth epochs from start_s on or its "
      "landmarks (reference 'truth', 'landmarks' or 'auto': truth if there is one), as `mfm_eval traj`; the labels "
      "name them in errors");
  m.def("read_trajectory", [](const fs::path& csv) {
        const auto traj = mfm::io::read_track_csv(csv);
        py::dict out;
        out["t_s"] = column(traj.t_s);
        out["xy_m"] = table(traj.p_n_m.size(), 2, [&](std::size_t i, double* r) { r[0] = traj.p_n_m[i].x(), r[1] = traj.p_n_m[i].y(); });
        return out;
      }, py::arg("path"), "Reads a trajectory CSV (mfm_locate --out): a dict of t_s and xy_m, as locate() gives");
  m.def("compare_maps", [](const mfm::map::MagneticMap& a, const mfm::map::MagneticMap& b) {
        const auto d = mfm::eval::compare_maps(a, b);
        py::dict out;
        out["reference_valid_cells"] = d.reference_valid_cells;
        out["common_cells"] = d.common_cells;
        out["north"] = stats_dict(d.north), out["east"] = stats_dict(d.east), out["up"] = stats_dict(d.up);
        out["magnitude"] = stats_dict(d.magnitude);
        out["xy_m"] = table(d.p_xy_m.size(), 2, [&](std::size_t i, double* r) { r[0] = d.p_xy_m[i].x(), r[1] = d.p_xy_m[i].y(); });
        out["d_north_uT"] = column(d.d_north_uT), out["d_east_uT"] = column(d.d_east_uT);
        out["d_up_uT"] = column(d.d_up_uT), out["d_magnitude_uT"] = column(d.d_magnitude_uT);
        return out;
      }, py::arg("a"), py::arg("b"),
      "Map B against map A (B - A) on A's valid cells where B has a value, as `mfm_map diff` (Table I): the four "
      "components' statistics and the per-cell differences with the cells' centres");
  m.def("error_stats", [](const std::vector<double>& errors) { return stats_dict(mfm::eval::error_stats(errors)); },
      py::arg("errors"), "n, mean, rms, p68, p95, max of errors, as `mfm_eval traj` (Table III)");
  m.def("true_start", [](const mfm::io::Recording& rec, double t_s) {
        for (const auto& p : rec.truth) {
          if (p.t_s < t_s) continue;
          double psi = 0;
          if (!mfm::device_heading<double>(p.q_b_n.toRotationMatrix(), &psi))
            throw std::invalid_argument("the true device heading is undefined at this time");
          return py::make_tuple(p.t_s, p.p_n_m.x(), p.p_n_m.y(), mfm::compass_from_enu_yaw(psi) * mfm::kRadToDeg<double>);
        }
        throw std::invalid_argument("the recording has no truth at or after this time");
      }, py::arg("recording"), py::arg("t_s"),
      "(t_s, x, y, heading_deg compass) of a simulated recording's truth at its first epoch at or after t_s: "
      "the start of the paper's protocol");
  m.def("simulate_scenario", [](const fs::path& out_dir, std::uint64_t seed, bool overwrite) {
        mfm::sim::ScenarioOptions o;
        o.seed = seed;
        py::gil_scoped_release release;
        mfm::sim::write_scenario(o, out_dir, overwrite, {});
      }, py::arg("out_dir"), py::kw_only(), py::arg("seed") = 1, py::arg("overwrite") = false,
      "Writes the default simulated scenario (survey/, tests/, truth_map.json), as `mfm_sim scenario`");
}
