// mfm_map: builds magnetic grid maps from survey recordings (paper Section IV), compares and draws
// them, and measures map building on the Aalto robot data.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/eval/map_diff.hpp"
#include "mfm/eval/map_prediction.hpp"
#include "mfm/io/aalto.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/map/build_map.hpp"
#include "mfm/types.hpp"
#include "mfm/version.hpp"

namespace fs = std::filesystem;

namespace {

std::string name_of(const fs::path& p) {
  const fs::path clean = p.filename().empty() ? p.parent_path() : p;
  return clean.filename().string();
}

std::string stats_row(const std::string& name, const mfm::eval::ErrorStats& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-28s %8zu %8.3f %8.3f %8.3f %8.3f %8.3f", name.c_str(), s.n, s.mean, s.rms, s.p68,
                s.p95, s.max);
  return buf;
}

std::string join(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s;
}

void print_cells(const mfm::map::MagneticMap& m, const mfm::map::RasterStats& c) {
  const auto& g = m.geometry();
  std::printf("grid: %.2f m x %.2f m = %.2f m2 (%d x %d cells of %.3g m; cell (0,0) centred at %.3f, %.3f)\n",
              g.cell_m * g.nx, g.cell_m * g.ny, g.cell_m * g.nx * g.cell_m * g.ny, g.nx, g.ny, g.cell_m, g.x0_m, g.y0_m);
  std::printf("cells: %d measured, %d interpolated (Eq. 6, radius %.3g m), %d empty, %d total\n", c.measured_cells,
              c.interpolated_cells, m.meta.creation.interpolation_radius_m,
              c.total_cells - c.measured_cells - c.interpolated_cells, c.total_cells);
}

void print_gp(const mfm::map::FieldGpReport& r) {
  std::printf("field model: Gaussian process over %zu samples of %d source(s) in %d pieces, %d cells; fit %.2f s, "
              "prediction %.2f s\n",
              r.samples, r.sources, r.pieces, r.cells_predicted, r.fit_s, r.predict_s);
  const char* names[3] = {"east", "north", "up"};
  if (!r.cv_rms_uT.empty()) {
    std::printf("  cross-piece prediction RMS [uT] per bin side:");
    for (std::size_t i = 0; i < r.bin_candidates_m.size(); ++i)
      std::printf("  %.2f m: %.3f / %.3f / %.3f", r.bin_candidates_m[i], r.cv_rms_uT[i][0], r.cv_rms_uT[i][1], r.cv_rms_uT[i][2]);
    std::printf("\n");
  }
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& h = r.hyper[k];
    std::printf("  %-5s bins %.2f m (%zu), lengthscale %.3f m, sigma_f %.3f uT, sigma_n %.3f uT, mean %.3f uT (%d iterations%s); "
                "%d tiles of %d functions\n",
                names[k], h.bin_m, r.bins[k], h.lengthscale_m, h.sigma_f_uT, h.sigma_n_uT, h.mean_uT, h.iterations,
                h.converged ? "" : ", not converged", r.tiles[k], r.basis_per_tile[k]);
  }
}

/// Control points and pose uncertainty of the smoothed sources (foot, landmarks), one line per
/// recording, then one line per control point the smoother could not reconcile.
void print_pose_reports(const mfm::map::BuildMapReport& rep) {
  bool header = false;
  for (const auto& r : rep.recordings) {
    const auto& p = r.pose_report;
    if (p.control_points == 0) continue;
    if (!header) {
      std::printf("%-24s %8s %8s %10s %10s %10s %12s %12s\n", "smoothed poses", "points", "flagged", "resid_m",
                  "sigma50_m", "sigmaMax_m", "hdgSig50_deg", "hdgSigMax_deg");
      header = true;
    }
    std::printf("%-24s %8zu %8zu %10.3f %10.3f %10.3f %12.2f %12.2f\n", r.name.c_str(), p.control_points,
                p.flagged.size(), p.residual_rms_m, p.sigma_median_m, p.sigma_max_m,
                p.heading_sigma_median_rad * mfm::kRadToDeg<double>, p.heading_sigma_max_rad * mfm::kRadToDeg<double>);
  }
  for (const auto& r : rep.recordings)
    for (const auto& f : r.pose_report.flagged)
      std::printf("flagged control point: %s t=%.2f s at (%.2f, %.2f) m, residual %.2f m (not reconciled; it pulls "
                  "little on the poses)\n",
                  r.name.c_str(), f.t_s, f.p_n_m.x(), f.p_n_m.y(), f.residual_m);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"Build magnetic grid maps from survey recordings (Section IV) and compare them (python -m mfm draws them)."};
  cli.set_version_flag("--version", mfm::kVersionString);
  cli.require_subcommand(1);
  bool force = false;

  // --- build --------------------------------------------------------------------------------
  auto* build = cli.add_subcommand("build", "Build the map of one floor from survey recordings");
  std::string out_map, poses = "auto", bias = "calibrate";
  std::vector<std::string> recs;
  std::optional<double> vertical_uT;
  mfm::map::BuildMapOptions bopt;
  build->add_option("--out", out_map, "Map file to write (JSON)")->required();
  build->add_option("--cell", bopt.raster.cell_m, "Cell size [m]")->check(mfm::app::Within(0.05, 10.0))->capture_default_str();
  build->add_option("--radius", bopt.raster.interpolation_radius_m,
                    "Search radius of the empty-cell interpolation (Eq. 6) [m]->check(mfm::app::Within(0.0, 100.0)); 0: none")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  build->add_option("--field", bopt.field_model,
                    "Field model of the cells: cell-mean (the paper's per-cell means, Eq. 7, and Eq. 6 for empty "
                    "cells) or gp (a Gaussian process over the same cells, with a predictive standard deviation)")
      ->check(CLI::IsMember({mfm::map::kFieldModelCellMean, mfm::map::kFieldModelGp}))
      ->capture_default_str();
  build->add_option("--poses", poses,
                    "Survey pose source: auto (per recording the best it has: foot, else landmarks, else reference), "
                    "foot (P-POS: foot IMU held to the control points), landmarks (the phone's PDR held to the "
                    "landmarks), reference (reference_poses.csv) or truth (truth.csv: a simulation check only)")
      ->check(CLI::IsMember(mfm::map::pose_source_names()))
      ->capture_default_str();
  build->add_option("--bias", bias,
                    "Magnetometer bias per recording: zero (stream taken as calibrated), calibrate (Eqs. 1-5 over "
                    "the survey poses; an unobservable bias is an error) or overlap (each recording's offset against "
                    "the other recordings' map where they overlap, their mean zero: phones calibrated by their OS, "
                    "differently)")
      ->check(CLI::IsMember({"zero", "calibrate", "overlap"}))
      ->capture_default_str();
  build->add_option("--vertical-uT", vertical_uT,
                    "calibrate: the known up component of the mean field [uT] (makes a survey that only turned "
                    "about the vertical observable)")->check(mfm::app::Within(-1e4, 1e4));
  build->add_option("--max-pose-gap", bopt.bias_options.max_pose_gap_s,
                    "Magnetometer samples in a gap between poses longer than this are dropped [s]")
      ->check(mfm::app::PositiveUpTo(1e4))
      ->capture_default_str();
  build->add_option("--floor", bopt.raster.floor, "Floor number of the map")->capture_default_str();
  bool no_wifi = false;
  build->add_flag("--no-wifi", no_wifi,
                  "Leave the recordings' Wi-Fi scans out of the map (by default each scan within the survey poses "
                  "becomes a fingerprint for mfm_locate's start without --init)");
  build->add_flag("--force", force, "Replace --out if it exists");
  build->add_option("recordings", recs, "Survey recording directories")->required();

  // --- diff ---------------------------------------------------------------------------------
  auto* diff = cli.add_subcommand("diff", "Differences MAP_B - MAP_A on common cells (Table I)");
  std::string map_a, map_b;
  diff->add_option("map_a", map_a, "Reference map A")->required();
  diff->add_option("map_b", map_b, "Map B")->required();

  // --- aalto --------------------------------------------------------------------------------
  auto* aalto = cli.add_subcommand("aalto", "Map from Aalto robot sequences, scored on another sequence");
  std::string aalto_dir, aalto_out;
  std::vector<int> train{1, 2, 3}, test{4};
  mfm::map::RasterOptions aopt;
  aalto->add_option("--data", aalto_dir, "Sensor folder (e.g. .../aalto_magnetic/invensense)")->required();
  aalto->add_option("--train", train, "Training sequences")->delimiter(',')->check(CLI::PositiveNumber)->capture_default_str();
  aalto->add_option("--test", test, "Test sequences (each scored on its own)")->delimiter(',')->check(CLI::PositiveNumber)->capture_default_str();
  aalto->add_option("--cell", aopt.cell_m, "Cell size [m]")->check(mfm::app::Within(0.05, 10.0))->capture_default_str();
  aalto->add_option("--radius", aopt.interpolation_radius_m, "Eq. 6 search radius [m]->check(mfm::app::Within(0.0, 100.0)); 0: none")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  aalto->add_option("--out", aalto_out, "Also write the training map here");
  aalto->add_flag("--force", force, "Replace --out if it exists");
  std::string aalto_field = mfm::map::kFieldModelCellMean;
  aalto->add_option("--field", aalto_field, "Field model: cell-mean (Eq. 7 and Eq. 6) or gp (mfm_map build --field)")
      ->check(CLI::IsMember({mfm::map::kFieldModelCellMean, mfm::map::kFieldModelGp}))
      ->capture_default_str();

  return mfm::app::guarded_main("mfm_map", cli, argc, argv, [&] {
    using Path = std::filesystem::path;
    using mfm::io::OutputKind;
    if (*build) {
      mfm::io::OutputSet outputs(force, std::vector<Path>(recs.begin(), recs.end()));
      outputs.declare(out_map, OutputKind::kMap);
      const auto t0 = std::chrono::steady_clock::now();
      bopt.poses.source = mfm::map::parse_pose_source(poses);
      bopt.bias = bias == "calibrate" ? mfm::map::BiasMode::kCalibrate
                  : bias == "overlap" ? mfm::map::BiasMode::kOverlap
                                      : mfm::map::BiasMode::kZero;
      if (vertical_uT) {
        bopt.bias_options.calibration.reference = mfm::MagReference::kVertical;
        bopt.bias_options.calibration.vertical_n_uT = *vertical_uT;
      }
      bopt.tool = std::string("mfm_map build ") + mfm::kVersionString;
      bopt.wifi_fingerprints = !no_wifi;
      std::vector<mfm::map::SurveyRecording> surveys;
      for (const auto& r : recs) surveys.push_back({name_of(r), mfm::io::read_recording(r)});
      mfm::map::BuildMapReport rep;
      const mfm::map::MagneticMap m = mfm::map::build_map(surveys, bopt, &rep);
      outputs.stage(out_map, [&](const Path& tmp) { mfm::map::write_map(m, tmp, false); });
      outputs.commit();
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

      std::printf("%zu recording(s), %s poses, %zu field samples pooled\n", rep.recordings.size(), poses.c_str(),
                  rep.field_samples);
      std::printf("%-24s %-9s %8s %8s %8s %8s  %-26s %s\n", "recording", "source", "poses", "mag", "used", "skipped",
                  "bias_b_uT", "bias verdict");
      for (const auto& r : rep.recordings) {
        char b[64];
        std::snprintf(b, sizeof b, "(%.2f, %.2f, %.2f)", r.bias_b_uT.x(), r.bias_b_uT.y(), r.bias_b_uT.z());
        std::printf("%-24s %-9s %8zu %8zu %8zu %8zu  %-26s %s\n", r.name.c_str(),
                    mfm::map::pose_source_name(r.pose_report.source).c_str(), r.poses, r.mag_samples, r.field_samples,
                    r.skipped_outside_span + r.skipped_in_gap, b, r.bias_verdict.c_str());
      }
      print_pose_reports(rep);
      print_cells(m, rep.cells);
      if (rep.gp) print_gp(*rep.gp);
      std::printf("area: %.1f m2 valid (%.1f m2 measured) from %.2f min of survey = %.1f m2/min\n", rep.valid_area_m2(),
                  rep.measured_area_m2(), rep.survey_duration_s / 60.0,
                  rep.survey_duration_s > 0 ? rep.valid_area_m2() / (rep.survey_duration_s / 60.0) : 0.0);
      if (rep.wifi_fingerprints > 0) {
        std::size_t scans = 0;
        for (const auto& r : rep.recordings) scans += r.wifi_scans;
        std::printf("wifi: %zu fingerprints (of %zu scans) of %zu access points\n", rep.wifi_fingerprints, scans,
                    rep.wifi_access_points);
      }
      std::printf("wrote %s in %.2f s\n", out_map.c_str(), secs);
    } else if (*diff) {
      const auto a = mfm::map::read_map(map_a);
      const auto b = mfm::map::read_map(map_b);
      const auto d = mfm::eval::compare_maps(a, b);
      std::printf("common cells: %zu of %zu valid cells of A (%zu where B is measured, %zu where B is interpolated)\n",
                  d.common_cells, d.reference_valid_cells, d.measured.cells, d.interpolated.cells);
      std::printf("%-28s %8s %8s %8s %8s %8s %8s\n", "component (B - A)", "cells", "mean_uT", "RMS_uT", "68%_uT", "95%_uT", "max_uT");
      const std::pair<const char*, mfm::eval::MapDiffStats> sets[] = {
          {"", {d.common_cells, d.north, d.east, d.up, d.magnitude}},
          {" (B measured)", d.measured},
          {" (B interpolated)", d.interpolated}};
      for (const auto& [suffix, st] : sets) {
        if (st.cells == 0) continue;
        std::printf("%s\n", stats_row(std::string("North") + suffix, st.north).c_str());
        std::printf("%s\n", stats_row(std::string("East") + suffix, st.east).c_str());
        std::printf("%s\n", stats_row(std::string("Vertical") + suffix, st.up).c_str());
        std::printf("%s\n", stats_row(std::string("Magnitude") + suffix, st.magnitude).c_str());
      }
    } else if (*aalto) {
      mfm::io::OutputSet outputs(force, {aalto_dir});
      if (!aalto_out.empty()) outputs.declare(aalto_out, OutputKind::kMap);
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<mfm::io::FieldSample> pooled;
      for (int s : train) {
        auto seq = mfm::io::read_aalto_sequence(aalto_dir, s);
        for (auto& f : seq) f.source = s;
        pooled.insert(pooled.end(), seq.begin(), seq.end());
      }
      std::vector<std::vector<mfm::io::FieldSample>> tests;
      for (int s : test) tests.push_back(mfm::io::read_aalto_sequence(aalto_dir, s));
      mfm::map::RasterStats cells;
      mfm::map::MagneticMap m = mfm::map::rasterize(pooled, aopt, &cells);
      std::optional<mfm::map::FieldGpReport> gp;
      if (aalto_field == mfm::map::kFieldModelGp) gp = mfm::map::fit_field_gp(pooled, m);
      m.meta.building = "Aalto magnetic-data " + name_of(aalto_dir);
      m.meta.provenance_json = "{\"tool\":\"mfm_map aalto " + std::string(mfm::kVersionString) + "\",\"train\":[" +
                               join(train) + "]}";
      const Eigen::Vector3d mean = mfm::eval::mean_field(pooled);
      std::printf("train %s (%s): %zu samples; mean field (%.3f, %.3f, %.3f) uT\n", join(train).c_str(),
                  name_of(aalto_dir).c_str(), pooled.size(), mean.x(), mean.y(), mean.z());
      print_cells(m, cells);
      if (gp) print_gp(*gp);
      for (std::size_t k = 0; k < test.size(); ++k) {
        const auto r = mfm::eval::evaluate_field_prediction(m, tests[k], mean);
        std::printf("\ntest %d: %zu samples, %zu covered by the map (%.1f %%); errors predicted - measured [uT]\n",
                    test[k], r.test_samples, r.covered, 100.0 * r.coverage());
        std::printf("%-28s %8s %8s %8s %8s %8s %8s\n", "predictor / component", "samples", "mean_uT", "RMS_uT", "68%_uT", "95%_uT",
                    "max_uT");
        const std::pair<const char*, const mfm::eval::FieldErrorStats*> rows[] = {
            {"bilinear", &r.bilinear}, {"nearest", &r.nearest}, {"mean-field", &r.mean_field},
            {"mean-field (all)", &r.mean_field_all}};
        for (const auto& [name, st] : rows) {
          std::printf("%s\n", stats_row(std::string(name) + " x", st->x).c_str());
          std::printf("%s\n", stats_row(std::string(name) + " y", st->y).c_str());
          std::printf("%s\n", stats_row(std::string(name) + " z", st->z).c_str());
          std::printf("%s\n", stats_row(std::string(name) + " |B|", st->magnitude).c_str());
        }
      }
      if (!aalto_out.empty()) {
        outputs.stage(aalto_out, [&](const Path& tmp) { mfm::map::write_map(m, tmp, false); });
        outputs.commit();
      }
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("\ndone in %.2f s\n", secs);
    }
  });
}
