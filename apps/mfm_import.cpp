// mfm_import: converts other formats to mfm recordings (docs/formats.md).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/map/wifi_fingerprints.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/version.hpp"

int main(int argc, char** argv) {
  CLI::App cli{"Convert sensor logs to mfm recordings (one directory of CSV streams + meta.json)."};
  cli.set_version_flag("--version", mfm::kVersionString);
  cli.require_subcommand(1);

  auto* gsd = cli.add_subcommand("getsensordata",
                                 "Import a GetSensorData logfile (.txt or .txt.gz; IPIN smartphone tracks)");
  std::string origin;
  double height_m = 0;
  std::string logfile, outdir;
  bool force = false;
  gsd->add_option("--origin", origin, "Geodetic origin of the local ENU frame: LAT,LON in degrees (WGS-84)")
      ->required()
      ->check([](const std::string& v) {
        double lat = 0, lon = 0;
        char extra = 0;
        if (std::sscanf(v.c_str(), "%lf,%lf%c", &lat, &lon, &extra) != 2) return std::string("expected LAT,LON in degrees");
        if (std::abs(lat) > 90 || std::abs(lon) > 180) return std::string("latitude must be in [-90, 90], longitude in [-180, 180]");
        return std::string();
      });
  gsd->add_option("--height", height_m, "Ellipsoidal height of the origin [m]")->check(mfm::app::Within(-1e5, 1e5))->capture_default_str();
  gsd->add_flag("--force", force, "Replace OUTDIR if it exists");
  gsd->add_option("logfile", logfile, "GetSensorData logfile")->required();
  gsd->add_option("outdir", outdir, "Recording directory to create")->required();

  return mfm::app::guarded_main("mfm_import", cli, argc, argv, [&] {
    if (*gsd) {
      const auto t0 = std::chrono::steady_clock::now();
      mfm::io::GetSensorDataOptions opt;
      std::sscanf(origin.c_str(), "%lf,%lf", &opt.origin.lat_deg, &opt.origin.lon_deg);  // checked above
      opt.origin.height_m = height_m;
      mfm::io::OutputSet out(force, {logfile});
      out.declare(outdir, mfm::io::OutputKind::kRecording);
      mfm::io::GetSensorDataReport rep;
      const mfm::io::Recording rec = mfm::io::import_getsensordata(logfile, opt, &rep);
      out.stage(outdir, [&](const std::filesystem::path& tmp) { mfm::io::write_recording(rec, tmp, false); });
      out.commit();
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      auto rate = [](const auto& s) { return mfm::io::median_rate_hz(mfm::io::times_of(s)); };
      char line[512];
      std::snprintf(line, sizeof line,
                    "mfm_import: %s -> %s: %s %s, acc %zu @ %.0f Hz, gyro %zu @ %.0f Hz, mag %zu @ %.0f Hz, "
                    "orientation %zu, landmarks %zu, wifi %zu readings in %zu scans, %.2f s",
                    logfile.c_str(), outdir.c_str(), rec.meta.device.manufacturer.c_str(),
                    rec.meta.device.model.c_str(), rec.acc_mps2.size(), rate(rec.acc_mps2), rec.gyro_radps.size(),
                    rate(rec.gyro_radps), rec.mag_uT.size(), rate(rec.mag_uT), rec.orientation.size(),
                    rec.landmarks.size(), rec.wifi.size(), mfm::map::wifi_scans(rec.wifi).size(), secs);
      std::cerr << line << '\n';
    }
  });
}
