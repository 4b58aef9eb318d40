// mfm_locate: positions a phone recording. Reads only the phone's own sensor streams and the map
// (never landmarks, control points, reference poses or truth): the PDR (Section V-A), magnetic
// matching (V-B) and their integration (V-C) in the paper's four modes (match/mfm_run.hpp).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/recording.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/track_files.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/match/mfm_run.hpp"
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
  CLI::App cli{"Position a phone recording: PDR (Section V-A) and magnetic field matching against a map (V-B, V-C); "
               "writes a trajectory CSV."};
  cli.set_version_flag("--version", mfm::kVersionString);
  std::string rec_dir, out, mode = "amfm-pdr", init, heading_source = "auto", step_model, map_file;
  mfm::match::MfmRunOptions mo;
  std::optional<double> init_time;
  double init_sigma = 1.0, heading_sigma_deg = 5.0, prior_sigma_deg = 20.0, declination_deg = 0.0, rate_hz = 10.0;
  double gyro_bias_sigma_dps = mfm::PdrParams<double>{}.init_gyro_bias_sigma_radps * mfm::kRadToDeg<double>;
  bool force = false;
  cli.add_option("recording", rec_dir, "Recording directory (acc.csv, gyro.csv, mag.csv, meta.json, ...)")->required();
  cli.add_option("--out", out, "Trajectory CSV to write (docs/formats.md, \"Trajectory file\")")->required();
  cli.add_option("--mode", mode,
                 "pdr: inertial PDR only; mfm: matching on the PDR profile, no feedback; mfm-pdr: matches fed back "
                 "with a fixed noise; amfm-pdr: fed back with the adaptive noise of Eqs. 23-26")
      ->check(CLI::IsMember({"pdr", "mfm", "mfm-pdr", "amfm-pdr"}))
      ->capture_default_str();
  cli.add_option("--map", map_file, "Magnetic map (mfm_map build); needed by every mode but pdr");
  std::string track_map_file;
  cli.add_option("--track-map", track_map_file,
                 "A second map of the same grid (e.g. mfm_map build --field gp of the same survey) matched on while "
                 "the hypotheses agree; --map finds the track (a bank of hypotheses only)");
  std::string match_log;
  cli.add_option("--match-log", match_log, "Also write every matching attempt to this CSV (docs/formats.md)");
  std::string dump_searches;
  cli.add_option("--dump-searches", dump_searches,
                 "Also write every candidate search's input to this JSON file, for bench/ replays (docs/formats.md)");
  cli.add_option("--threads", mo.threads, "Threads of the candidate search (0: the machine's)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  cli.add_option("--match-interval", mo.locator.match_interval_m, "Walking between matching attempts [m]")
      ->check(mfm::app::Within(0.1, 1000.0))
      ->capture_default_str();
  cli.add_option("--profile-length", mo.locator.profile.length_m, "Length of the matched profile [m]")
      ->check(CLI::Range(2.0, 19.0))
      ->capture_default_str();
  cli.add_option("--dtw-band", mo.locator.match.dtw_band_fraction, "DTW band half-width as a fraction of the profile")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  double translation_step = mo.locator.match.translation_step_m, rotation_step_deg = mo.locator.match.rotation_step_rad * mfm::kRadToDeg<double>;
  cli.add_option("--search-step", translation_step, "Translation step of the candidate grid [m]")
      ->check(mfm::app::Within(0.01, 10.0))
      ->capture_default_str();
  cli.add_option("--search-rotation-step", rotation_step_deg, "Rotation step of the candidate grid [deg]")
      ->check(mfm::app::Within(0.05, 90.0))
      ->capture_default_str();
  double max_rotation_deg = mo.locator.match.max_rotation_halfwidth_rad * mfm::kRadToDeg<double>;
  cli.add_option("--max-window", mo.locator.match.max_halfwidth_m,
                 "Largest translation half-width of the search window [m] (it is 3 sigma of the position, at least 1 m)")
      ->check(mfm::app::PositiveUpTo(1e4))
      ->capture_default_str();
  cli.add_option("--max-rotation", max_rotation_deg,
                 "Largest rotation half-width of the search window [deg] (3 sigma of the heading, at least 2 deg)")
      ->check(CLI::Range(2.0, 180.0))
      ->capture_default_str();
  cli.add_option("--min-valid", mo.locator.match.min_valid_fraction,
                 "Fraction of the profile a candidate must have on valid map cells")
      ->check(CLI::Range(0.1, 1.0))
      ->capture_default_str();
  cli.add_option("--fixed-sigma", mo.locator.fixed_sigma_m, "mfm-pdr: the fixed noise of a match [m]")
      ->check(mfm::app::PositiveUpTo(1e4))
      ->capture_default_str();
  cli.add_option("--min-sigma", mo.locator.min_sigma_m, "amfm-pdr: floor of the adaptive match noise [m]")
      ->check(mfm::app::PositiveUpTo(1e4))
      ->capture_default_str();
  cli.add_option("--noise-scale", mo.locator.adaptive_noise_scale, "amfm-pdr: factor on the Eqs. 23-26 match sigma")
      ->check(mfm::app::PositiveUpTo(1e3))
      ->capture_default_str();
  bool no_refine_scale = false;
  cli.add_flag("--no-scale-refinement", no_refine_scale,
               "Refine a match's translation and rotation only, not the profile's scale (the paper's xi)");
  double min_heading_sigma_deg = mo.locator.min_heading_sigma_rad * mfm::kRadToDeg<double>;
  cli.add_option("--min-heading-sigma", min_heading_sigma_deg, "amfm-pdr: floor of a heading fix's sigma [deg]")
      ->check(mfm::app::PositiveUpTo(180.0))
      ->capture_default_str();
  bool no_heading_feedback = false;
  cli.add_flag("--no-heading-feedback", no_heading_feedback,
               "amfm-pdr: feed the match's position alone, not its rotation as a heading (the paper's scheme)");
  cli.add_option("--gate", mo.locator.gate_nis, "Reject a match whose normalised innovation squared exceeds this (0: no gate)")
      ->check(mfm::app::Within(0.0, 1e9))
      ->capture_default_str();
  cli.add_option("--pose-gate", mo.locator.gate_pose_nis,
                 "amfm-pdr with heading feedback: also reject a match whose pose (position and heading) NIS exceeds "
                 "this (0: the position gate alone)")
      ->check(mfm::app::Within(0.0, 1e9))
      ->capture_default_str();
  cli.add_option("--confirm", mo.locator.confirm_matches,
                 "Consistent successive matches required before the first fix (1: use the first match)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  cli.add_option("--reseat-after", mo.locator.reseat_after,
                 "Gate-refused, mutually consistent successive matches that reseat the filter on the match (0: never)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  std::string window_edge = mo.locator.refuse_window_edge ? "refuse" : "use";
  cli.add_option("--window-edge", window_edge,
                 "A match whose best candidate lies on the border of the translation window: refuse it (it counts "
                 "towards a reseat) or use it")
      ->check(CLI::IsMember({"refuse", "use"}))
      ->capture_default_str();
  cli.add_option("--widen-after", mo.locator.widen_after,
                 "Successive misses (off the map, or refused at the window's edge) after which the search window is "
                 "widened until a window holds a match (0: never)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  cli.add_option("--widen-factor", mo.locator.widen_factor, "... by this factor on the window's sigma")
      ->check(CLI::Range(1.0, 100.0))
      ->capture_default_str();
  cli.add_option("--chain-tolerance", mo.locator.chain_tolerance_m,
                 "Successive matches agree when the later is within this of the earlier carried by the PDR [m]")
      ->check(mfm::app::PositiveUpTo(1e4))
      ->capture_default_str();
  double chain_tolerance_deg = mo.locator.chain_tolerance_rad * mfm::kRadToDeg<double>;
  cli.add_option("--chain-rotation-tolerance", chain_tolerance_deg,
                 "... and their rotations within this [deg]")
      ->check(mfm::app::PositiveUpTo(180.0))
      ->capture_default_str();
  cli.add_option("--init", init,
                 "Start X,Y[,HEADING]: position [m, x east, y north] and optionally the walking heading [deg, "
                 "compass: clockwise from north]. Without it: the matching modes start from a Wi-Fi fix when the map has "
                 "fingerprints and the recording Wi-Fi scans, else search the whole map (a bank of hypotheses seeded by "
                 "the field, docs/matching.md); the pdr mode starts at 0,0; the heading from the phone");
  bool no_wifi = false;
  cli.add_flag("--no-wifi", no_wifi, "Without --init: no Wi-Fi fix, search the whole map");
  bool wifi_start_only = false;
  cli.add_flag("--wifi-start-only", wifi_start_only,
               "Without --init: Wi-Fi fixes the start only; the later scans do not weigh the hypotheses");
  cli.add_option("--init-time", init_time, "Time [s] at which --init holds (default: as soon as the phone is aligned)")->check(mfm::app::Within(-1e10, 1e10));
  cli.add_option("--init-sigma", init_sigma, "Standard deviation of the start position [m]")->check(mfm::app::Within(0.0, 1e4))->capture_default_str();
  cli.add_option("--heading-sigma", heading_sigma_deg, "Standard deviation of a heading given in --init [deg]")
      ->check(mfm::app::Within(0.0, 180.0))->capture_default_str();
  cli.add_option("--heading-source", heading_source,
                 "Without a heading in --init: auto (orientation stream, else magnetometer), orientation, magnetometer, "
                 "none (unknown: for --hypotheses)")
      ->check(CLI::IsMember({"auto", "orientation", "magnetometer", "none"}))
      ->capture_default_str();
  cli.add_option("--heading-prior-sigma", prior_sigma_deg, "Standard deviation of the phone's own heading [deg]")
      ->check(mfm::app::Within(0.0, 180.0))->capture_default_str();
  cli.add_option("--declination", declination_deg, "Magnetic declination, east positive [deg], for the phone's heading")
      ->check(mfm::app::Within(-180.0, 180.0))->capture_default_str();
  cli.add_option("--scale-sigma", mo.locator.pdr.init_scale_sigma,
                 "Prior standard deviation of the step-length scale (the fixes estimate it)")
      ->check(mfm::app::PositiveUpTo(10.0))
      ->capture_default_str();
  cli.add_option("--gyro-bias-sigma", gyro_bias_sigma_dps,
                 "Prior standard deviation of the gyro bias per axis [deg/s] (still periods and fixes estimate it)")
      ->check(mfm::app::PositiveUpTo(100.0))
      ->capture_default_str();
  cli.add_option("--step-model", step_model, "Step-length model L = A + B f: A,B [m, m/Hz] (default 0.20,0.25)");
  cli.add_option("--cadence-ratio", mo.locator.pdr.step_length.cadence_ratio_max,
                 "A step gives the walking speed only when it and the step before it came at walking intervals "
                 "at most this many times apart (a regular gait: docs/pdr.md); 0 any walking interval")
      ->check(CLI::Validator(
          [](std::string& s) -> std::string {
            const double v = std::strtod(s.c_str(), nullptr);
            return v == 0.0 || (v >= 1.0 && v <= 10.0) ? std::string() : "give 0 (off) or a ratio in [1, 10]";
          },
          "0 or [1 - 10]"))
      ->check(mfm::app::Within(0.0, 10.0))
      ->capture_default_str();
  cli.add_option("--hypotheses", mo.hypotheses,
                 "Start hypotheses (docs/matching.md): 0 auto (a heading in --init: the paper's single hypothesis; else "
                 "the particle filter around the start, the phone's heading weighing its turns; with --acquire tiles the "
                 "phone's heading runs 12 start headings about it), 1 the single hypothesis, N > 1 a bank of N start "
                 "headings")
      ->check(CLI::Range(0, mfm::match::RunBank::kMaxHypotheses))
      ->capture_default_str();
  cli.add_option("--evidence-dof", mo.bank.evidence_dof_per_m,
                 "Hypotheses: independent profile samples per metre of walking in their weights (docs/matching.md)")
      ->check(CLI::Range(1e-3, 100.0))
      ->capture_default_str();
  cli.add_option("--miss-ratio", mo.bank.miss_cost_ratio,
                 "Hypotheses: a match off the map counts as this times the round's best cost")
      ->check(CLI::Range(1.0, 1e6))
      ->capture_default_str();
  cli.add_option("--seed-profile", mo.bank.seed_profile_m,
                 "Seeded starts (no heading given, a start sigma >= 2 m, or no --init): the first profile is searched over "
                 "the start's area once it is this long [m] (0: the full 13 m)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  cli.add_option("--seeds", mo.bank.seeds, "... and its best distinct places kept as hypotheses at most")
      ->check(CLI::Range(1, mfm::match::RunBank::kMaxHypotheses))
      ->capture_default_str();
  cli.add_option("--first-match", mo.bank.first_match_m,
                 "Hypotheses: they match from this much profile on [m] (0: only the full 13 m)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  cli.add_option("--lost-after", mo.bank.lost_after,
                 "Hypotheses: unused matches in a row after which the converged walk is re-spread (0: never)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  cli.add_option("--prune", mo.bank.prune_log_weight,
                 "Hypotheses: drop those this far below the best in log weight")
      ->check(CLI::Range(1e-3, 1e3))
      ->capture_default_str();
  std::string acquire = "particles";
  cli.add_option("--acquire", acquire,
                 "Seeded starts: tiles (one search of the first profile over the start's area) or particles (a "
                 "particle filter along the walk until it converges; docs/matching.md)")
      ->check(CLI::IsMember({"tiles", "particles"}))
      ->capture_default_str();
  cli.add_option("--particles", mo.bank.particle.particles, "Particle acquisition: particles")
      ->check(CLI::Range(16, mfm::match::RunBank::kMaxParticles))
      ->capture_default_str();
  cli.add_option("--tracking-particles", mo.bank.particle.tracking_particles,
                 "Particle tracking: the particles once they have converged (at most --particles)")
      ->check(CLI::Range(16, mfm::match::RunBank::kMaxParticles))
      ->capture_default_str();
  cli.add_option("--pf-field-sigma", mo.bank.particle.field_sigma_uT,
                 "Particle acquisition: a profile point's field noise per component [uT]")
      ->check(CLI::Range(0.01, 1000.0))
      ->capture_default_str();
  cli.add_option("--pf-offset-walk", mo.bank.particle.offset_walk_uT,
                 "Particle acquisition: random walk of the body-frame field offset per sqrt(m) walked [uT]")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  cli.add_option("--pf-off-map", mo.bank.particle.off_map_chi2,
                 "Particle acquisition: a profile point off the map's valid cells counts as this chi-square")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  cli.add_option("--pf-min-walk", mo.bank.particle.min_walk_m,
                 "Particle acquisition: no convergence before this much walking [m]")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  cli.add_option("--pf-converged-weight", mo.bank.particle.converged_weight,
                 "Particle acquisition: converged when this share of the weight is within 2 m and 15 deg of the mean")
      ->check(CLI::Range(0.01, 1.0))
      ->capture_default_str();
  cli.add_option("--pf-fast-rate", mo.bank.particle.fast_rate,
                 "Particle acquisition: lost and found, the fast average's rate per profile point (0: off)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cli.add_option("--pf-inject-radius", mo.bank.particle.inject_radius_m,
                 "Particle acquisition: lost and found, particles re-drawn within this of the mean [m]")
      ->check(CLI::Range(0.1, 1000.0))
      ->capture_default_str();
  cli.add_option("--pf-seed", mo.bank.particle.seed, "Particle acquisition: the particles' random generator's seed")
      ->capture_default_str();
  bool no_particle_tracking = false;
  cli.add_flag("--no-particle-tracking", no_particle_tracking,
               "Particle acquisition: the particles only find the start; the hypothesis's matching tracks from there "
               "(default: the particles go on, their pose fixes the filter)");
  cli.add_flag("--match-while-tracking", mo.bank.match_while_particles_track,
               "Particle tracking: the hypothesis also matches (its DTW fixes beside the particles')");
  cli.add_option("--rate", rate_hz, "Output rate [Hz]")->check(mfm::app::PositiveUpTo(1000.0))->capture_default_str();
  cli.add_flag("--force", force, "Replace the output file if it exists");

  return mfm::app::guarded_main("mfm_locate", cli, argc, argv, [&] {
    mo.bank.acquisition = acquire == "particles" ? mfm::SeedAcquisition::Particles : mfm::SeedAcquisition::Tiles;
    mo.bank.particle_tracking = !no_particle_tracking;
    mfm::pdr::StartOptions& o = mo.start;
    mo.locator.mode = mfm::match::parse_locate_mode(mode);
    mo.locator.heading_feedback = !no_heading_feedback;
    mo.locator.min_heading_sigma_rad = min_heading_sigma_deg * mfm::kDegToRad<double>;
    mo.locator.chain_tolerance_rad = chain_tolerance_deg * mfm::kDegToRad<double>;
    mo.locator.refuse_window_edge = window_edge == "refuse";
    mo.locator.match.refine_scale = !no_refine_scale;
    mo.locator.match.translation_step_m = translation_step;
    mo.locator.match.rotation_step_rad = rotation_step_deg * mfm::kDegToRad<double>;
    mo.locator.match.max_rotation_halfwidth_rad = max_rotation_deg * mfm::kDegToRad<double>;
    if (mo.locator.mode != mfm::match::LocateMode::kPdr && map_file.empty())
      throw std::runtime_error("--mode " + mode + " needs --map MAP (or --mode pdr)");
    if (!init.empty()) {
      const auto v = parse_numbers(init, "--init");
      if (v.size() != 2 && v.size() != 3) throw CLI::ValidationError("--init", "give X,Y or X,Y,HEADING");
      if (std::abs(v[0]) > 1e7 || std::abs(v[1]) > 1e7 || (v.size() == 3 && std::abs(v[2]) > 3600))
        throw CLI::ValidationError("--init", "'" + init + "': X and Y within 1e7 m, the heading within 3600 deg");
      o.start_xy_m = Eigen::Vector2d(v[0], v[1]);
      if (v.size() == 3) o.start_heading_rad = mfm::compass_from_enu_yaw(v[2] * mfm::kDegToRad<double>);
    } else if (mo.locator.mode != mfm::match::LocateMode::kPdr) {
      o.position_known = false;
    }
    mo.wifi = !no_wifi;
    mo.wifi_weighs_hypotheses = !wifi_start_only;
    if (!step_model.empty()) {
      const auto v = parse_numbers(step_model, "--step-model");
      if (v.size() != 2) throw CLI::ValidationError("--step-model", "give A,B");
      mo.locator.pdr.step_length.a_m = v[0];
      mo.locator.pdr.step_length.b_m_per_hz = v[1];
    }
    mo.locator.pdr.init_gyro_bias_sigma_radps = gyro_bias_sigma_dps * mfm::kDegToRad<double>;
    o.start_time_s = init_time;
    o.start_sigma_m = init_sigma;
    o.start_heading_sigma_rad = heading_sigma_deg * mfm::kDegToRad<double>;
    o.heading_prior_sigma_rad = prior_sigma_deg * mfm::kDegToRad<double>;
    o.declination_rad = declination_deg * mfm::kDegToRad<double>;
    o.heading_source = heading_source == "orientation"    ? mfm::pdr::HeadingSource::Orientation
                       : heading_source == "magnetometer" ? mfm::pdr::HeadingSource::Magnetometer
                       : heading_source == "none"         ? mfm::pdr::HeadingSource::None
                                                          : mfm::pdr::HeadingSource::Auto;
    mo.locator.output_rate_hz = rate_hz;
    if (!dump_searches.empty() && mo.locator.mode == mfm::match::LocateMode::kPdr)
      throw std::runtime_error("--dump-searches: the pdr mode searches nothing");
    // All outputs or none; none may replace an input.
    std::vector<std::filesystem::path> inputs{rec_dir};
    if (!map_file.empty()) inputs.emplace_back(map_file);
    if (!track_map_file.empty()) inputs.emplace_back(track_map_file);
    mfm::io::OutputSet outputs(force, inputs);
    outputs.declare(out, mfm::io::OutputKind::kTrackCsv);
    if (!match_log.empty()) outputs.declare(match_log, mfm::io::OutputKind::kMatchLog);
    if (!dump_searches.empty()) outputs.declare(dump_searches, mfm::io::OutputKind::kSearchDump);
    mo.record_searches = !dump_searches.empty();

    const auto rec = mfm::io::read_recording(rec_dir);
    std::optional<mfm::map::MagneticMap> map;
    if (mo.locator.mode != mfm::match::LocateMode::kPdr) {
      map = mfm::map::read_map(map_file);
      if (rec.meta.origin && map->meta.origin && *rec.meta.origin != *map->meta.origin)
        throw std::runtime_error(map_file + ": the map's geodetic origin differs from the recording's (different local frames)");
    }
    std::optional<mfm::map::MagneticMap> track_map;
    if (!track_map_file.empty()) {
      if (!map) throw CLI::ValidationError("--track-map", "needs a matching mode and --map");
      track_map = mfm::map::read_map(track_map_file);
      mo.track_map = &*track_map;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const auto res = mfm::match::run_mfm(rec, map ? &*map : nullptr, mo);
    const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto& track = res.track;
    using Path = std::filesystem::path;
    outputs.stage(out, [&](const Path& tmp) { mfm::io::write_track_csv(track.epochs, tmp, mode, rec.meta.origin, false); });
    if (!match_log.empty())
      outputs.stage(match_log, [&](const Path& tmp) { mfm::io::write_match_log_csv(res.events, tmp, false); });
    if (!dump_searches.empty()) {
      mfm::io::SearchDump dump;
      dump.recording = rec_dir;
      dump.map_file = std::filesystem::absolute(map_file).string();
      dump.params = mo.locator.match;
      dump.searches = res.searches;
      outputs.stage(dump_searches, [&](const Path& tmp) { mfm::io::write_search_dump(dump, tmp, false); });
    }
    outputs.commit();

    double dist = 0;
    for (std::size_t i = 1; i < track.epochs.size(); ++i)
      dist += (track.epochs[i].p_n_m - track.epochs[i - 1].p_n_m).head<2>().norm();
    const auto& c = track.counters;
    std::fprintf(stderr,
                 "mfm_locate: %s: aligned at %.2f s, start %.2f s, heading %.1f deg (compass, from %s); %ld steps "
                 "(%ld with speed), %ld gaps (%.2f s), %ld gyro-bias fixes at rest, path %.1f m, final step scale %.3f; "
                 "wrote %zu epochs to %s\n",
                 rec_dir.c_str(), track.aligned_at_s, track.start_time_s,
                 mfm::compass_from_enu_yaw(track.start_heading_rad) * mfm::kRadToDeg<double>, track.heading_source.c_str(),
                 c.steps, c.forward_updates, c.gaps, c.gap_time_s, c.rest_bias_updates, dist,
                 track.epochs.empty() ? 1.0 : track.epochs.back().step_scale, track.epochs.size(), out.c_str());
    if (mo.locator.mode != mfm::match::LocateMode::kPdr) {
      const auto& m = res.counters;
      const double span = track.epochs.empty() ? 0.0 : track.epochs.back().t_s - track.epochs.front().t_s;
      std::fprintf(stderr,
                   "mfm_locate: %s: %ld matching attempts, %ld fixes (%ld reseats), %ld held for confirmation, "
                   "%ld rejected by the gate, %ld at the window's edge, %ld off the map, %ld in a widened window, "
                   "%ld flat field, %ld too short, %ld failed; %ld candidates, %.2f s searching; run %.2f s for %.1f s "
                   "of walk (real-time factor %.1f)\n",
                   mode.c_str(), m.attempts, m.fixes, m.reseats, m.pending, m.rejected_gate, m.rejected_edge,
                   m.no_valid_candidate, m.widened, m.not_observable, m.profile_too_short, m.other_failures,
                   m.candidates, m.search_s, run_s, span, run_s > 0 ? span / run_s : 0.0);
      if (res.mag_first_bad != mfm::MagVerdict::Unknown && m.mag_fault_s > 0) {
        std::fprintf(stderr,
                     "mfm_locate: warning: %s: the magnetometer is implausible (%s: %s) from %.2f s, %ld blocks of %.0f s; "
                     "no matching for %.1f s of the walk: PDR only there (match column 'mag-fault')\n",
                     rec_dir.c_str(), mfm::mag_verdict_name(res.mag_first_bad),
                     res.mag_first_bad == mfm::MagVerdict::Stuck
                         ? "it does not move while the phone turns"
                         : "its field magnitude is not the Earth's: dead, or in other units than uT",
                     res.mag_first_bad_s, res.mag_bad_blocks, mo.locator.mag_sanity.block_s, m.mag_fault_s);
      }
    }
    if (!o.position_known && mo.wifi) {
      if (res.wifi_fix)
        std::fprintf(stderr, "mfm_locate: Wi-Fi start: (%.1f, %.1f) m, sigma %.1f m, from the scan at %.2f s (%d readings "
                     "on the map's access points, %d fingerprints, nearest %.1f dB); %d later fixes weighed the hypotheses\n",
                     res.wifi_fix->p_n_m.x(), res.wifi_fix->p_n_m.y(), res.start_sigma_m, res.wifi_scan_t_s,
                     res.wifi_fix->readings, res.wifi_fix->neighbours, res.wifi_fix->distance_dB, res.wifi_observations);
      else
        std::fprintf(stderr, "mfm_locate: no Wi-Fi start (%s): the whole map\n", res.wifi_none_reason.c_str());
    }
    if (res.hypotheses > 1 || std::isfinite(res.seeded_at_s) || !o.position_known) {
      // Where the bank converged: time and walking since the start.
      const double tc = res.converged_at_s;
      double walked = 0;
      for (const auto& e : track.epochs)
        if (e.t_s <= tc) walked = e.walked_m;
      if (std::isfinite(res.seeded_at_s) && res.particles > 0)
        std::fprintf(stderr, "mfm_locate: acquired by %d particles over %ld map cells within %.1f m of the start: one "
                     "hypothesis at %.2f s after %.1f m of walking; %ld particle fixes (%.3f s of particles)\n",
                     res.particles, res.particle_cells, mo.bank.particle.k_sigma * res.start_sigma_m, res.seeded_at_s,
                     res.particle_walked_m, res.particle_fixes, res.seed_search_s);
      else if (std::isfinite(res.seeded_at_s))
        std::fprintf(stderr, "mfm_locate: seeded %d hypotheses at %.2f s from a search of %ld tiles (%ld candidates, "
                     "%.3f s over %.2f s of the walk) within %.1f m of the start\n",
                     res.seeds, res.seeded_at_s, res.seed_tiles, res.seed_candidates, res.seed_search_s,
                     res.seeded_at_s - res.seed_scan_began_s, mo.locator.match.k_sigma * res.start_sigma_m);
      else if (res.particles > 0)
        std::fprintf(stderr, "mfm_locate: the %d particles did not converge in %.1f m of walking\n", res.particles,
                     res.particle_walked_m);
      else if (res.start_sigma_m >= mo.bank.seed_above_sigma_m)
        std::fprintf(stderr, "mfm_locate: not seeded: the walk never filled a profile with enough of it on the map\n");
      const auto& last = track.epochs.back();
      if (std::isfinite(tc))
        std::fprintf(stderr, "mfm_locate: %d hypotheses: converged at %.2f s after %.1f m; %d re-spreads; at the end %d live, "
                     "%d clusters\n",
                     res.hypotheses, tc, walked, res.respreads, last.hypotheses, last.clusters);
      else
        std::fprintf(stderr, "mfm_locate: %d hypotheses: not converged; at the end %d live, %d clusters\n", res.hypotheses,
                     last.hypotheses, last.clusters);
    }
  });
}
