// mfm_eval: scores trajectories and maps the way the paper's tables do, and draws the figures.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/eval/field_stats.hpp"
#include "mfm/eval/wifi_eval.hpp"
#include "mfm/eval/stats.hpp"
#include "mfm/eval/trajectory_eval.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/eval/map_prediction.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/version.hpp"

namespace fs = std::filesystem;

namespace {

std::string row(const std::string& name, const mfm::eval::ErrorStats& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-34s %8zu %8.3f %8.3f %8.3f %8.3f", name.c_str(), s.n, s.rms, s.p68, s.p95, s.max);
  return buf;
}

std::string name_of(const fs::path& p) {
  const fs::path clean = p.filename().empty() ? p.parent_path() : p;
  return clean.parent_path().filename().string() == "tests" ? "tests/" + clean.filename().string()
                                                              : clean.filename().string();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"Score trajectories and maps as the paper's tables (RMS, 68 %, 95 %) and draw the figures."};
  cli.set_version_flag("--version", mfm::kVersionString);
  cli.require_subcommand(1);

  // --- traj ---------------------------------------------------------------------------------
  auto* traj = cli.add_subcommand("traj", "Position errors of trajectories against truth or landmarks (Table III, Fig. 12-13)");
  std::vector<std::string> recs, trajs;
  std::string reference = "auto", cdf_csv;
  double t_start = -1e300;
  bool force = false;
  traj->add_option("--rec", recs, "Recording with the reference (truth.csv or landmarks.csv); one per --traj")->required();
  traj->add_option("--traj", trajs, "Trajectory CSV (t_s,x_m,y_m,...), e.g. from mfm_locate; one per --rec")->required();
  traj->add_option("--reference", reference, "truth (simulation), landmarks (real logs) or auto")
      ->check(CLI::IsMember({"auto", "truth", "landmarks"}))
      ->capture_default_str();
  traj->add_option("--start", t_start, "Score only from this time on [s]")->check(mfm::app::Within(-1e10, 1e10));
  traj->add_option("--cdf", cdf_csv, "Write the CDF of all errors (error_m,fraction) to this CSV");
  traj->add_flag("--force", force, "Replace output files that exist");

  // --- field -------------------------------------------------------------------------------
  auto* fieldc = cli.add_subcommand(
      "field", "How well a map predicts the true field along simulated walks (truth.csv + truth_field.csv)");
  std::string field_map;
  std::vector<std::string> field_recs;
  fieldc->add_option("--map", field_map, "Map to score (from mfm_map build)")->required();
  fieldc->add_option("recordings", field_recs, "Simulated recordings (e.g. sim/tests/*)")->required();

  // --- field-stats --------------------------------------------------------------------------
  auto* fstats = cli.add_subcommand("field-stats", "Statistics of the magnetic field along walks (simulated vs real)");
  std::vector<std::string> fs_recs;
  std::string source = "auto", bias = "zero";
  fstats->add_option("recordings", fs_recs, "Recordings")->required();
  fstats->add_option("--source", source,
                     "truth: true field along the true path (simulation); landmarks: magnetometer along landmarks "
                     "with the phone's orientation (real logs); auto: truth if present")
      ->check(CLI::IsMember({"auto", "truth", "landmarks"}))
      ->capture_default_str();
  fstats->add_option("--bias", bias,
                     "landmarks only: zero (the stream is already calibrated, as GetSensorData's MAGN) or "
                     "calibrate (Eqs. 1-5, reported with its observability)")
      ->check(CLI::IsMember({"zero", "calibrate"}))
      ->capture_default_str();

  // --- wifi --------------------------------------------------------------------------------
  auto* wific = cli.add_subcommand("wifi", "How well a map's Wi-Fi fingerprints place walks' scans (against truth or landmarks) and how well the scans fit them (medians: nearest signal distance, share of readings on known access points, RSS offset)");
  std::string wifi_map;
  std::vector<std::string> wifi_recs;
  mfm::map::WifiFixOptions wifi_opt;
  wific->add_option("--map", wifi_map, "Map with fingerprints (mfm_map build of recordings with wifi.csv)")->required();
  wific->add_option("--k", wifi_opt.k, "Nearest fingerprints averaged")->check(CLI::Range(1, 100))->capture_default_str();
  wific->add_option("--min-sigma", wifi_opt.min_sigma_m, "Floor of a fix's sigma [m]")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  wific->add_option("--missing-dBm", wifi_opt.missing_dBm, "RSS of an access point one of two scans did not hear")
      ->check(CLI::Range(-150.0, 0.0))
      ->capture_default_str();
  bool wifi_no_offset = false;
  wific->add_flag("--no-offset", wifi_no_offset, "Do not remove the phones' RSS offset before the signal distance");
  wific->add_option("recordings", wifi_recs, "Recordings with wifi.csv and truth.csv or landmarks.csv")->required();

  return mfm::app::guarded_main("mfm_eval", cli, argc, argv, [&] {
    if (*wific) {
      const auto m = mfm::map::read_map(wifi_map);
      if (m.meta.wifi.empty())
        throw std::runtime_error(wifi_map + ": the map has no Wi-Fi fingerprints (mfm_map build of recordings with wifi.csv)");
      wifi_opt.compensate_offset = !wifi_no_offset;
      std::vector<double> all, all_sigma, first;
      std::size_t scans = 0, unfixed = 0;
      std::printf("%-34s %8s %8s %8s %8s %8s %8s %9s %9s %8s %8s %9s\n", "recording", "fixes", "RMS_m", "68%_m", "95%_m",
                  "max_m", "sigma_m", "in2.45sd", "first_m", "dist_dB", "known", "offset_dB");
      std::vector<double> all_dist, all_known, all_offset;
      auto median = [](const std::vector<double>& v) {
        return v.empty() ? std::numeric_limits<double>::quiet_NaN() : mfm::eval::quantile(v, 0.5);
      };
      auto print = [&](const std::string& name, const std::vector<double>& e, const std::vector<double>& sd, double f,
                       const std::vector<double>& dist, const std::vector<double>& known, const std::vector<double>& off) {
        const auto s = mfm::eval::error_stats(e);
        double mean_sd = 0;
        std::size_t in = 0;
        for (std::size_t i = 0; i < e.size(); ++i) {
          mean_sd += sd[i] / static_cast<double>(e.size());
          in += e[i] <= 2.45 * sd[i];
        }
        std::printf("%s %8.2f %8.3f %9.2f %8.2f %8.3f %9.2f\n", row(name, s).c_str(), mean_sd,
                    e.empty() ? 0.0 : static_cast<double>(in) / static_cast<double>(e.size()), f, median(dist),
                    median(known), median(off));
      };
      for (const auto& r : wifi_recs) {
        const auto rec = mfm::io::read_recording(r);
        mfm::eval::WifiFixErrors e;
        try {
          e = mfm::eval::wifi_fix_errors(rec, m, wifi_opt);
        } catch (const std::runtime_error& x) {
          throw std::runtime_error(r + ": " + x.what());
        }
        print(name_of(r), e.error_m, e.sigma_m, e.first_error_m, e.distance_dB, e.known_share, e.offset_dB);
        all_dist.insert(all_dist.end(), e.distance_dB.begin(), e.distance_dB.end());
        all_known.insert(all_known.end(), e.known_share.begin(), e.known_share.end());
        all_offset.insert(all_offset.end(), e.offset_dB.begin(), e.offset_dB.end());
        all.insert(all.end(), e.error_m.begin(), e.error_m.end());
        all_sigma.insert(all_sigma.end(), e.sigma_m.begin(), e.sigma_m.end());
        if (std::isfinite(e.first_error_m)) first.push_back(e.first_error_m);
        scans += e.scans;
        unfixed += e.unfixed;
      }
      const auto fs = mfm::eval::error_stats(first);
      print("all", all, all_sigma, fs.rms, all_dist, all_known, all_offset);
      std::printf("%zu scans, %zu without a fix; the scans nearest the first landmark: RMS %.2f m, 68%% %.2f m, max %.2f m\n",
                  scans, unfixed, fs.rms, fs.p68, fs.max);
      return;
    }
    if (*traj) {
      if (recs.size() != trajs.size())
        throw std::runtime_error("traj: give one --rec per --traj (" + std::to_string(recs.size()) + " vs " +
                                 std::to_string(trajs.size()) + ")");
      // All outputs or none; none may replace an input.
      std::vector<fs::path> inputs(recs.begin(), recs.end());
      inputs.insert(inputs.end(), trajs.begin(), trajs.end());
      mfm::io::OutputSet outputs(force, inputs);
      if (!cdf_csv.empty()) outputs.declare(cdf_csv, mfm::io::OutputKind::kCdfCsv);
      std::vector<double> all;
      double rms_sum = 0;
      std::printf("%-34s %8s %8s %8s %8s %8s\n", "trajectory", "points", "RMS_m", "68%_m", "95%_m", "max_m");
      for (std::size_t i = 0; i < recs.size(); ++i) {
        const auto rec = mfm::io::read_recording(recs[i]);
        const auto est = mfm::io::read_track_csv(trajs[i]);
        const auto e = mfm::eval::errors_vs_reference(est, rec, reference, t_start, recs[i], trajs[i]);
        const auto s = mfm::eval::error_stats(e.error_m);
        const std::string name = name_of(recs[i]);
        std::printf("%s\n", row(name, s).c_str());
        rms_sum += s.rms;
        all.insert(all.end(), e.error_m.begin(), e.error_m.end());
      }
      const auto s_all = mfm::eval::error_stats(all);
      std::printf("%s\n", row("all (pooled)", s_all).c_str());
      std::printf("%-34s %8zu %8.3f\n", "mean of RMS", recs.size(), rms_sum / double(recs.size()));
      if (!cdf_csv.empty()) {
        std::string text = "error_m,fraction\n";
        char buf[64];
        for (const auto& [x, f] : mfm::eval::empirical_cdf(all)) {
          std::snprintf(buf, sizeof buf, "%.6f,%.6f\n", x, f);
          text += buf;
        }
        outputs.stage_file(cdf_csv, text);
      }
      outputs.commit();
    } else if (*fieldc) {
      const auto m = mfm::map::read_map(field_map);
      std::vector<mfm::io::FieldSample> all;
      for (const auto& r : field_recs) {
        const auto rec = mfm::io::read_recording(r);
        std::vector<mfm::io::FieldSample> s;
        try {
          s = mfm::eval::true_field_samples(rec);
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(r + ": " + e.what());
        }
        all.insert(all.end(), s.begin(), s.end());
      }
      const auto res = mfm::eval::evaluate_field_prediction(m, all, mfm::eval::map_mean_field(m));
      std::printf("%zu recording(s), %zu true-field samples, %zu covered by the map (%.1f %%); predicted - true [uT]\n",
                  field_recs.size(), res.test_samples, res.covered, 100.0 * res.coverage());
      std::printf("%-34s %8s %8s %8s %8s %8s\n", "predictor / component", "samples", "RMS_uT", "68%_uT", "95%_uT", "max_uT");
      const std::pair<const char*, const mfm::eval::FieldErrorStats*> rows[] = {
          {"bilinear", &res.bilinear}, {"nearest cell", &res.nearest}, {"map mean field", &res.mean_field}};
      for (const auto& [name, st] : rows) {
        // FieldSample x = east, y = north, z = up (ENU).
        std::printf("%s\n", row(std::string(name) + " North", st->y).c_str());
        std::printf("%s\n", row(std::string(name) + " East", st->x).c_str());
        std::printf("%s\n", row(std::string(name) + " Vertical", st->z).c_str());
        std::printf("%s\n", row(std::string(name) + " Magnitude", st->magnitude).c_str());
      }
    } else if (*fstats) {
      std::printf("%-34s %7s %8s %8s %8s %8s %8s %8s\n", "recording", "len_m", "mean|B|", "std|B|", "stdUp", "L_raw_m",
                  "L_dt_m", "note");
      std::vector<std::vector<double>> cols(6);
      for (const auto& r : fs_recs) {
        const auto rec = mfm::io::read_recording(r);
        std::string src = source;
        if (src == "auto") src = (!rec.truth.empty() && !rec.truth_field_n_uT.empty()) ? "truth" : "landmarks";
        mfm::eval::FieldProfile prof;
        std::string note = src;
        if (src == "truth") {
          prof = mfm::eval::profile_from_truth(rec);
        } else {
          Eigen::Vector3d b = Eigen::Vector3d::Zero();
          if (bias == "calibrate") {
            const auto cal = mfm::eval::calibrate_mag_over_landmarks(rec);
            b = cal.bias_b_uT;
            note += cal.observable ? ",bias ok" : ",bias UNOBSERVABLE";
          } else {
            note += ",bias 0";
          }
          prof = mfm::eval::profile_from_landmarks(rec, b);
        }
        const auto s = mfm::eval::field_stats(prof);
        std::printf("%-34s %7.1f %8.2f %8.2f %8.2f %8.2f %8.2f  %s\n", name_of(r).c_str(), s.length_m, s.mean_magnitude_uT,
                    s.std_magnitude_uT, s.std_vertical_uT, s.corr_length_m, s.corr_length_detrended_m, note.c_str());
        const double v[6] = {s.length_m, s.mean_magnitude_uT, s.std_magnitude_uT, s.std_vertical_uT, s.corr_length_m,
                             s.corr_length_detrended_m};
        for (int k = 0; k < 6; ++k)
          if (std::isfinite(v[k])) cols[static_cast<std::size_t>(k)].push_back(v[k]);
      }
      auto med = [](const std::vector<double>& x) { return x.empty() ? NAN : mfm::eval::quantile(x, 0.5); };
      std::printf("%-34s %7.1f %8.2f %8.2f %8.2f %8.2f %8.2f\n", "median", med(cols[0]), med(cols[1]), med(cols[2]),
                  med(cols[3]), med(cols[4]), med(cols[5]));
    }
  });
}
