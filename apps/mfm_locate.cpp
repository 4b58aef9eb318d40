// mfm_locate: positions a phone recording. Reads only the phone's own sensor streams (never
// landmarks, control points, reference poses or truth). Today: --mode pdr (Section V-A); the
// matching modes join with the magnetic matching.
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/pdr/pdr_run.hpp"
#include "mfm/version.hpp"

namespace {

std::vector<double> parse_numbers(const std::string& s, const char* what) {
  std::vector<double> v;
  std::size_t pos = 0;
  while (pos <= s.size()) {
    const std::size_t comma = s.find(',', pos);
    const std::string item = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(x))
      throw CLI::ValidationError(what, "'" + s + "' is not a comma-separated list of numbers");
    v.push_back(x);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"Position a phone recording: PDR (Section V-A) over its accelerometer and gyroscope; writes a trajectory CSV."};
  cli.set_version_flag("--version", mfm::kVersionString);
  std::string rec_dir, out, mode = "pdr", init, heading_source = "auto", step_model;
  std::optional<double> init_time;
  double init_sigma = 1.0, heading_sigma_deg = 5.0, prior_sigma_deg = 20.0, declination_deg = 0.0, rate_hz = 10.0;
  bool force = false;
  cli.add_option("recording", rec_dir, "Recording directory (acc.csv, gyro.csv, mag.csv, meta.json, ...)")->required();
  cli.add_option("--out", out, "Trajectory CSV to write (docs/formats.md, \"Trajectory file\")")->required();
  cli.add_option("--mode", mode, "pdr: inertial PDR only")->check(CLI::IsMember({"pdr"}))->capture_default_str();
  cli.add_option("--init", init,
                 "Start X,Y[,HEADING]: position [m, x east, y north] and optionally the walking heading [deg, "
                 "compass: clockwise from north]. Default 0,0 and the heading from the phone");
  cli.add_option("--init-time", init_time, "Time [s] at which --init holds (default: as soon as the phone is aligned)");
  cli.add_option("--init-sigma", init_sigma, "Standard deviation of the start position [m]")->capture_default_str();
  cli.add_option("--heading-sigma", heading_sigma_deg, "Standard deviation of a heading given in --init [deg]")
      ->capture_default_str();
  cli.add_option("--heading-source", heading_source,
                 "Without a heading in --init: auto (orientation stream, else magnetometer), orientation, magnetometer")
      ->check(CLI::IsMember({"auto", "orientation", "magnetometer"}))
      ->capture_default_str();
  cli.add_option("--heading-prior-sigma", prior_sigma_deg, "Standard deviation of the phone's own heading [deg]")
      ->capture_default_str();
  cli.add_option("--declination", declination_deg, "Magnetic declination, east positive [deg], for the phone's heading")
      ->capture_default_str();
  cli.add_option("--step-model", step_model, "Step-length model L = A + B f: A,B [m, m/Hz] (default 0.20,0.25)");
  cli.add_option("--rate", rate_hz, "Output rate [Hz]")->check(CLI::PositiveNumber)->capture_default_str();
  cli.add_flag("--force", force, "Replace the output file if it exists");

  return mfm::app::guarded_main("mfm_locate", cli, argc, argv, [&] {
    mfm::pdr::PdrRunOptions o;
    if (!init.empty()) {
      const auto v = parse_numbers(init, "--init");
      if (v.size() != 2 && v.size() != 3) throw std::runtime_error("--init: give X,Y or X,Y,HEADING");
      o.start_xy_m = Eigen::Vector2d(v[0], v[1]);
      if (v.size() == 3) o.start_heading_rad = mfm::compass_from_enu_yaw(v[2] * mfm::kDegToRad<double>);
    }
    if (!step_model.empty()) {
      const auto v = parse_numbers(step_model, "--step-model");
      if (v.size() != 2) throw std::runtime_error("--step-model: give A,B");
      o.params.step_length.a_m = v[0];
      o.params.step_length.b_m_per_hz = v[1];
    }
    if (!(init_sigma >= 0)) throw std::runtime_error("--init-sigma must not be negative");
    o.start_time_s = init_time;
    o.start_sigma_m = init_sigma;
    o.start_heading_sigma_rad = heading_sigma_deg * mfm::kDegToRad<double>;
    o.heading_prior_sigma_rad = prior_sigma_deg * mfm::kDegToRad<double>;
    o.declination_rad = declination_deg * mfm::kDegToRad<double>;
    o.heading_source = heading_source == "orientation"    ? mfm::pdr::HeadingSource::Orientation
                       : heading_source == "magnetometer" ? mfm::pdr::HeadingSource::Magnetometer
                                                          : mfm::pdr::HeadingSource::Auto;
    o.output_rate_hz = rate_hz;
    if (std::filesystem::exists(out) && !force) throw std::runtime_error(out + ": already exists (use --force to replace it)");

    const auto rec = mfm::io::read_recording(rec_dir);
    const auto track = mfm::pdr::run_pdr(rec, o);
    mfm::pdr::write_track_csv(track, out, mode, rec.meta.origin, force);

    double dist = 0;
    for (std::size_t i = 1; i < track.epochs.size(); ++i)
      dist += (track.epochs[i].p_n_m - track.epochs[i - 1].p_n_m).head<2>().norm();
    const auto& c = track.counters;
    std::fprintf(stderr,
                 "mfm_locate: %s: aligned at %.2f s, start %.2f s, heading %.1f deg (compass, from %s); %ld steps "
                 "(%ld with speed), %ld gaps (%.2f s), path %.1f m, final step scale %.3f; wrote %zu epochs to %s\n",
                 rec_dir.c_str(), track.aligned_at_s, track.start_time_s,
                 mfm::compass_from_enu_yaw(track.start_heading_rad) * mfm::kRadToDeg<double>, track.heading_source.c_str(),
                 c.steps, c.forward_updates, c.gaps, c.gap_time_s, dist,
                 track.epochs.empty() ? 1.0 : track.epochs.back().step_scale, track.epochs.size(), out.c_str());
  });
}
