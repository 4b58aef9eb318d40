// Magnetic matching over whole recordings and its integration with the PDR (match/mfm_run.hpp):
// a simulated walk located on a map of its floor's true field (a map with no survey error, so the
// test is about the matching and the integration), in the four modes; the multithreaded search
// against the single-threaded one; the trajectory's match columns; bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "mfm/eval/trajectory_eval.hpp"
#include "mfm/frames.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/map/build_map.hpp"
#include "mfm/map/magnetic_map.hpp"
#include "mfm/io/error.hpp"
#include "mfm/io/search_dump.hpp"
#include "mfm/io/text_file.hpp"
#include "mfm/io/track_files.hpp"
#include "mfm/match/mfm_run.hpp"
#include "mfm/sim/scenario.hpp"
#include "sim_walk.hpp"
#include "test_data.hpp"

namespace {

using namespace mfm;

using test::SimCase;
using test::sim_case;

match::MfmRunOptions options_from_truth(const SimCase& c, match::LocateMode mode) {
  match::MfmRunOptions o;
  o.locator.mode = mode;
  o.start.start_time_s = c.start.t_s;
  o.start.start_xy_m = c.start.p_n_m.head<2>();
  o.start.start_sigma_m = 1.0;
  double psi0 = 0;
  EXPECT_TRUE(device_heading<double>(c.start.q_b_n.toRotationMatrix(), &psi0));
  o.start.start_heading_rad = psi0;
  o.start.start_heading_sigma_rad = 5.0 * kDegToRad<double>;
  o.threads = 2;
  return o;
}

/// RMS horizontal error of the output epochs against the truth.
double rms_error(const pdr::PdrTrack& track, const io::Recording& rec) {
  double se = 0;
  std::size_t j = 0, n = 0;
  for (const auto& e : track.epochs) {
    while (j + 1 < rec.truth.size() && rec.truth[j + 1].t_s <= e.t_s) ++j;
    se += (e.p_n_m.head<2>() - rec.truth[j].p_n_m.head<2>()).squaredNorm();
    ++n;
  }
  return std::sqrt(se / double(n));
}

TEST(MfmRun, ModeNamesRoundTrip) {
  for (const char* n : {"pdr", "mfm", "mfm-pdr", "amfm-pdr"})
    EXPECT_EQ(match::locate_mode_name(match::parse_locate_mode(n)), n);
  EXPECT_THROW(match::parse_locate_mode("teleport"), std::invalid_argument);
}

// Measured (seed 5, session 6): PDR RMS 7.77 m; amfm-pdr 0.96 m, 69 attempts, 69 fixes. The bounds leave room for other
// library versions, not for a matching that does not work.
TEST(MfmRun, MatchingOnTheTrueFieldBeatsThePdr) {
  const SimCase c = sim_case(5);
  const auto pdr = match::run_mfm(c.rec, c.map, options_from_truth(c, match::LocateMode::kPdr));
  const auto amfm = match::run_mfm(c.rec, c.map, options_from_truth(c, match::LocateMode::kAmfmPdr));
  const double e_pdr = rms_error(pdr.track, c.rec), e_amfm = rms_error(amfm.track, c.rec);
  std::printf("[ info     ] PDR RMS %.2f m; amfm-pdr RMS %.2f m, %ld attempts, %ld fixes, %ld rejected\n", e_pdr, e_amfm,
              amfm.counters.attempts, amfm.counters.fixes, amfm.counters.rejected_gate);
  EXPECT_TRUE(pdr.events.empty());
  EXPECT_EQ(pdr.counters.attempts, 0);
  EXPECT_GT(amfm.counters.attempts, 10);
  EXPECT_GT(amfm.counters.fixes, amfm.counters.attempts / 2);
  EXPECT_EQ(static_cast<long>(amfm.events.size()), amfm.counters.attempts);
  EXPECT_LT(e_amfm, 1.5);
  EXPECT_LT(e_amfm, 0.7 * e_pdr);
  // The output says per epoch what the matching did; a fix reaches the 10 Hz output.
  long matched = 0, coasting = 0;
  for (const auto& e : amfm.track.epochs) {
    matched += e.match == MatchState::Matched;
    coasting += e.match == MatchState::Coasting;
    EXPECT_NE(e.match, MatchState::None);  // a matching mode says what the matching did at every epoch
  }
  EXPECT_EQ(matched, amfm.counters.fixes);
  EXPECT_GT(coasting, matched);
  for (const auto& e : pdr.track.epochs) EXPECT_EQ(e.match, MatchState::None);

  // The other two modes run and match too; mfm has no feedback: the PDR inside is untouched, so
  // the output differs from the PDR's by the offset only.
  for (auto mode : {match::LocateMode::kMfm, match::LocateMode::kMfmPdr}) {
    const auto r = match::run_mfm(c.rec, c.map, options_from_truth(c, mode));
    EXPECT_GT(r.counters.fixes, 5) << match::locate_mode_name(mode);
    EXPECT_LT(rms_error(r.track, c.rec), e_pdr) << match::locate_mode_name(mode);
    if (mode == match::LocateMode::kMfm) {
      ASSERT_EQ(r.track.epochs.size(), pdr.track.epochs.size());
      for (std::size_t i = 0; i < r.track.epochs.size(); ++i)
        ASSERT_LT((r.track.epochs[i].p_n_m.head<2>() - r.track.epochs[i].offset_xy_m -
                   pdr.track.epochs[i].p_n_m.head<2>()).norm(),
                  1e-9);
    }
  }
}

// A magnetometer that cannot be matched gives no fix, never a confident wrong one: dead (zeros), in
// Gauss read as uT, or stuck at one reading while the phone turns: the matching is off (every epoch
// after the first judged block says mag-fault) and the output is the PDR's. A 10 s dropout to
// zeros in the middle stops the matching there, and it resumes once the profile has refilled.
TEST(MfmRun, AnImplausibleMagnetometerTurnsTheMatchingOff) {
  const SimCase c = sim_case(5);
  const auto opt = options_from_truth(c, match::LocateMode::kAmfmPdr);
  const auto clean = match::run_mfm(c.rec, c.map, opt);
  EXPECT_EQ(clean.mag_first_bad, MagVerdict::Unknown);
  EXPECT_EQ(clean.counters.mag_fault_s, 0.0);
  ASSERT_GT(clean.counters.fixes, 10);
  const Eigen::Vector3d m0 = c.rec.mag_uT.front().v;
  const std::pair<const char*, std::function<Eigen::Vector3d(const Eigen::Vector3d&)>> faults[] = {
      {"dead", [](const Eigen::Vector3d&) { return Eigen::Vector3d::Zero(); }},
      {"gauss", [](const Eigen::Vector3d& m) { return Eigen::Vector3d(0.01 * m); }},
      {"stuck", [m0](const Eigen::Vector3d&) { return m0; }}};
  for (const auto& [name, f] : faults) {
    io::Recording rec = c.rec;
    for (auto& s : rec.mag_uT) s.v = f(s.v);
    const auto r = match::run_mfm(rec, c.map, opt);
    // The PDR of the same recording (its rest gyro bias reads the magnetometer too).
    const auto pdr = match::run_mfm(rec, c.map, options_from_truth(c, match::LocateMode::kPdr));
    EXPECT_EQ(r.counters.attempts, 0) << name;
    EXPECT_EQ(r.counters.fixes, 0) << name;
    EXPECT_EQ(r.mag_first_bad, std::string(name) == "stuck" ? MagVerdict::Stuck : MagVerdict::Magnitude) << name;
    ASSERT_EQ(r.track.epochs.size(), pdr.track.epochs.size()) << name;
    long fault = 0;
    for (std::size_t i = 0; i < r.track.epochs.size(); ++i) {
      const auto& e = r.track.epochs[i];
      EXPECT_NE(e.match, MatchState::Matched) << name;
      fault += e.match == MatchState::MagFault;
      EXPECT_LT((e.p_n_m - pdr.track.epochs[i].p_n_m).norm(), 1e-9) << name << ": the output is the PDR's";
    }
    EXPECT_GT(fault, static_cast<long>(r.track.epochs.size()) * 9 / 10) << name;
  }
  // A dropout to zeros from 40 to 50 s.
  io::Recording rec = c.rec;
  for (auto& s : rec.mag_uT)
    if (s.t_s >= 40 && s.t_s < 50) s.v.setZero();
  const auto r = match::run_mfm(rec, c.map, opt);
  EXPECT_EQ(r.mag_first_bad, MagVerdict::Magnitude);
  EXPECT_GT(r.counters.mag_fault_s, 10.0);
  long before = 0, during = 0, after = 0;
  for (const auto& e : r.events) {
    if (!e.accepted) continue;
    before += e.t_s < 40;
    during += e.t_s >= 40 && e.t_s < 50;
    after += e.t_s >= 50;
  }
  EXPECT_GT(before, 3);
  EXPECT_EQ(during, 0);
  EXPECT_GT(after, 3);
  std::printf("[ info     ] dropout 40-50 s: %.1f s without matching; fixes before %ld, during %ld, after %ld\n",
              r.counters.mag_fault_s, before, during, after);
}

// Measurement (run by hand: --gtest_also_run_disabled_tests; docs/results.md, 4/6 Done when 5): the
// consistency of the reported covariance on simulated walks (located on their floor's true field
// from the true pose at 4 s, amfm-pdr, one hypothesis and the default): the share of output epochs
// whose horizontal error lies inside the 95 % ellipse of P_xy (e^T P^-1 e <= 5.991).
TEST(MfmRun, DISABLED_MeasureNeesOnSimulatedWalks) {
  for (int hyp : {1, 0}) {
    long in = 0, n = 0;
    double nees_sum = 0;
    for (std::uint64_t seed = 1; seed <= 8; ++seed) {
      const SimCase c = sim_case(seed);
      auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
      o.hypotheses = hyp;
      const auto r = match::run_mfm(c.rec, c.map, o);
      long in_w = 0, n_w = 0;
      std::size_t j = 0;
      for (const auto& e : r.track.epochs) {
        while (j + 1 < c.rec.truth.size() && c.rec.truth[j + 1].t_s <= e.t_s) ++j;
        const Eigen::Vector2d err = e.p_n_m.head<2>() - c.rec.truth[j].p_n_m.head<2>();
        const Eigen::Matrix2d P = e.P_xy_m2 + Eigen::Matrix2d::Identity() * 1e-12;
        const double nees = err.dot(P.ldlt().solve(err));
        in_w += nees <= 5.991;
        ++n_w;
        nees_sum += nees;
      }
      std::printf("[ info     ] hypotheses %d seed %d: %ld of %ld epochs inside the 95 %% ellipse (%.1f %%), RMS %.2f m\n", hyp,
                  int(seed), in_w, n_w, 100.0 * double(in_w) / double(n_w), rms_error(r.track, c.rec));
      in += in_w;
      n += n_w;
    }
    std::printf("[ info     ] hypotheses %d: %ld of %ld epochs inside (%.1f %%), mean NEES %.2f (2 expected)\n", hyp, in, n,
                100.0 * double(in) / double(n), nees_sum / double(n));
  }
}

// The Wi-Fi start on simulation: no position, no heading; the floor's access points surveyed on a
// 2 m grid (the sim's own model: a survey with every cell visited) as the map's fingerprints, the
// walk's own scans (sim/wifi.hpp: another phone offset, noise, shadowing) fix its start, and the
// seeded bank, weighed by the later scans, converges onto the truth.
TEST(MfmRun, SimulatedWalkWithNoPositionStartsFromWifi) {
  SimCase c = sim_case(5);
  const sim::World world = sim::default_world(5);
  sim::Rng rng(77);
  for (const sim::AccessPoint& ap : world.access_points) c.map.meta.wifi.access_points.push_back(ap.bssid);
  const sim::Rect& outline = world.floor.outline;
  for (double y = outline.y0_m + 1; y < outline.y1_m; y += 2.0)
    for (double x = outline.x0_m + 1; x < outline.x1_m; x += 2.0) {
      map::WifiFingerprint f;
      f.p_n_m = Eigen::Vector2d(x, y);
      for (std::size_t i = 0; i < world.access_points.size(); ++i) {
        const double rss = std::round(sim::mean_rss_dBm(world.access_points[i], Eigen::Vector3d(x, y, 1.3), world.wifi) +
                                      world.wifi.noise_dB * rng.normal());
        if (rss > world.wifi.floor_dBm) f.rss_dBm.emplace_back(static_cast<std::uint32_t>(i), rss);
      }
      c.map.meta.wifi.fingerprints.push_back(f);
    }
  ASSERT_FALSE(c.rec.wifi.empty());
  match::MfmRunOptions o;
  o.locator.mode = match::LocateMode::kAmfmPdr;
  o.start.start_time_s = c.start.t_s;
  o.start.position_known = false;
  o.threads = 2;
  const match::MfmRunResult r = match::run_mfm(c.rec, c.map, o);
  ASSERT_TRUE(r.wifi_fix.has_value()) << r.wifi_none_reason;
  const double fix_error = (r.wifi_fix->p_n_m - c.start.p_n_m.head<2>()).norm();
  EXPECT_LT(fix_error, 8.0);
  EXPECT_GT(r.wifi_observations, 3);
  ASSERT_TRUE(std::isfinite(r.seeded_at_s));
  ASSERT_TRUE(std::isfinite(r.converged_at_s));
  EXPECT_TRUE(r.track.epochs.back().converged);
  // After convergence: the tracking of a known start.
  pdr::PdrTrack after = r.track;
  after.epochs.clear();
  for (const auto& e : r.track.epochs)
    if (e.t_s >= r.converged_at_s) after.epochs.push_back(e);
  const double rms_after = rms_error(after, c.rec);
  std::printf("[ info     ] Wi-Fi fix %.2f m off, converged at %.1f s (start %.1f s), %.2f m RMS after\n", fix_error,
              r.converged_at_s, c.start.t_s, rms_after);
  EXPECT_LT(r.converged_at_s - c.start.t_s, 60.0);
  EXPECT_LT(rms_after, 1.5);
}

// The threaded search gives the single-threaded result for any thread count (a whole run is the
// same bytes).
TEST(MfmRun, ResultDoesNotDependOnTheThreadCount) {
  const SimCase c = sim_case(6);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.threads = 1;
  const auto a = match::run_mfm(c.rec, c.map, o);
  o.threads = 3;
  const auto b = match::run_mfm(c.rec, c.map, o);
  ASSERT_GT(a.counters.attempts, 5);
  ASSERT_EQ(a.events.size(), b.events.size());
  for (std::size_t i = 0; i < a.events.size(); ++i) {
    EXPECT_EQ(a.events[i].fix_xy_m, b.events[i].fix_xy_m);
    EXPECT_EQ(a.events[i].match.best_score, b.events[i].match.best_score);
  }
  ASSERT_EQ(a.track.epochs.size(), b.track.epochs.size());
  for (std::size_t i = 0; i < a.track.epochs.size(); ++i) ASSERT_EQ(a.track.epochs[i].p_n_m, b.track.epochs[i].p_n_m);
}

// The searches of a run recorded (the replay bench's input, io/search_dump.hpp): recording
// changes nothing; the dump file reads back bit for bit; each search replayed gives the run's own
// best score, and the three search kernels (a lookup per point; cell-aligned; cell-aligned with
// the DTW in lanes) agree on it: the same best candidate and counts, the same scores (to rounding
// between a lookup and the cell-aligned weights, bit for bit between the last two).
TEST(MfmRun, RecordedSearchesReplayToTheRunsResultWithEveryKernel) {
  const SimCase c = sim_case(6);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.threads = 1;
  const auto plain = match::run_mfm(c.rec, c.map, o);
  o.record_searches = true;
  const auto res = match::run_mfm(c.rec, c.map, o);
  EXPECT_TRUE(plain.searches.empty());
  ASSERT_GT(res.searches.size(), 5u);
  ASSERT_EQ(plain.track.epochs.size(), res.track.epochs.size());
  for (std::size_t i = 0; i < res.track.epochs.size(); ++i) ASSERT_EQ(plain.track.epochs[i].p_n_m, res.track.epochs[i].p_n_m);

  io::SearchDump dump;
  dump.recording = "sim";
  dump.map_file = "true-field";
  dump.params = o.locator.match;
  dump.params.min_valid_fraction = 0.75;  // a non-default value travels too
  dump.searches = res.searches;
  const auto file = mfm::test::scratch_dir("mfm_search_dump") / "searches.json";
  io::write_search_dump(dump, file, false);
  const io::SearchDump back = io::read_search_dump(file);
  EXPECT_EQ(back.recording, "sim");
  EXPECT_EQ(back.params.min_valid_fraction, 0.75);
  EXPECT_EQ(back.params.translation_step_m, dump.params.translation_step_m);
  EXPECT_EQ(back.params.rotation_step_rad, dump.params.rotation_step_rad);
  ASSERT_EQ(back.searches.size(), res.searches.size());
  for (std::size_t i = 0; i < back.searches.size(); ++i) {
    const auto &a = res.searches[i], &b = back.searches[i];
    ASSERT_EQ(a.t_s, b.t_s);
    ASSERT_EQ(a.P_search_xy_m2, b.P_search_xy_m2);
    ASSERT_EQ(a.heading_sigma_rad, b.heading_sigma_rad);
    ASSERT_EQ(a.points.size(), b.points.size());
    for (std::size_t j = 0; j < a.points.size(); ++j) {
      ASSERT_EQ(a.points[j].p_xy_m, b.points[j].p_xy_m) << i << " " << j;
      ASSERT_EQ(a.points[j].C_b_n, b.points[j].C_b_n);
      ASSERT_EQ(a.points[j].m_b_uT, b.points[j].m_b_uT);
      ASSERT_EQ(a.points[j].t_mid_s, b.points[j].t_mid_s);
      ASSERT_EQ(a.points[j].sample_count, b.points[j].sample_count);
    }
  }

  // Replayed: the run's own best score (the events of the searched attempts, in order).
  using Matcher = MagMatcher<double, match::kProfileCapacity>;
  auto m = std::make_unique<Matcher>();
  auto ws = std::make_unique<MatchWorkspace<double, match::kProfileCapacity>>();
  std::size_t e = 0, compared = 0;
  for (const auto& s : back.searches) {
    while (e < res.events.size() && res.events[e].t_s != s.t_s) ++e;
    ASSERT_LT(e, res.events.size()) << "no event at " << s.t_s;
    MatchSearchResult<double> r[3];
    for (int k = 0; k < 3; ++k) {
      MatchParams<double> p = o.locator.match;
      p.cell_aligned = p.prefilter = k >= 1;
      p.batched_dtw = k >= 2;
      ASSERT_EQ(m->prepare(c.map.view(), s.points.data(), static_cast<int>(s.points.size()), s.P_search_xy_m2,
                           s.heading_sigma_rad, p),
                MatchStatus::Ok);
      r[k] = m->search(*ws);
    }
    EXPECT_EQ(std::memcmp(&r[2].best_score, &res.events[e].match.best_score, sizeof(double)), 0) << s.t_s;
    EXPECT_EQ(r[0].best_index, r[2].best_index) << s.t_s;
    EXPECT_EQ(r[0].evaluated, r[2].evaluated);
    EXPECT_EQ(r[0].skipped, r[2].skipped);
    EXPECT_NEAR(r[0].best_score, r[2].best_score, 1e-9 * r[2].best_score);
    EXPECT_NEAR(r[0].second_score, r[2].second_score, 1e-9 * r[2].second_score);
    EXPECT_EQ(r[1].best_index, r[2].best_index);
    EXPECT_EQ(std::memcmp(&r[1].best_score, &r[2].best_score, sizeof(double)), 0);
    EXPECT_EQ(std::memcmp(&r[1].second_score, &r[2].second_score, sizeof(double)), 0);
    ++compared;
  }
  EXPECT_EQ(compared, res.searches.size());
}

TEST(MfmRun, ASearchDumpThatIsNotOneIsRefusedNamingTheFile) {
  const auto dir = mfm::test::scratch_dir("mfm_search_dump_bad");
  const auto write = [&](const std::string& name, const std::string& text) {
    const auto f = dir / name;
    io::write_file_atomic(f, text);
    return f;
  };
  for (const auto& [name, text] : std::vector<std::pair<std::string, std::string>>{
           {"not_json.json", "{\"format\": "},
           {"other.json", "{\"format\": \"mfm-map\", \"format_version\": 1}"},
           {"short_point.json", "{\"format\": \"mfm-search-dump\", \"format_version\": 1, \"recording\": \"r\", \"map\": \"m\", "
                                "\"params\": {}, \"searches\": []}"}}) {
    const auto f = write(name, text);  // the third: params without their fields
    try {
      io::read_search_dump(f);
      ADD_FAILURE() << name << " was read";
    } catch (const io::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
    }
  }
}

// A gate that refuses nearly every match: alone it leaves the PDR uncorrected; with reseats a
// chain of mutually consistent refused matches puts the filter back on them (match/mfm_run.hpp).
TEST(MfmRun, ConsistentRefusedMatchesReseatTheFilter) {
  const SimCase c = sim_case(5);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.locator.gate_nis = 1e-4;
  o.locator.gate_pose_nis = 1e-4;
  // The uncorrected PDR's window would grow to 10 m: slow, and not the point. At 3 m (with the
  // PDR's regular-gait rule, docs/pdr.md) a chain broken by a wrong match leaves the truth outside
  // the window for the rest of the walk; 3.5 m and above recover alike.
  o.locator.match.max_halfwidth_m = 4;
  o.locator.reseat_after = 0;
  const auto never = match::run_mfm(c.rec, c.map, o);
  o.locator.reseat_after = 3;
  const auto reseated = match::run_mfm(c.rec, c.map, o);
  const double e_never = rms_error(never.track, c.rec), e_reseat = rms_error(reseated.track, c.rec);
  std::printf("[ info     ] gate 1e-4: %.2f m (%ld fixes); with reseats %.2f m (%ld fixes, %ld reseats)\n", e_never,
              never.counters.fixes, e_reseat, reseated.counters.fixes, reseated.counters.reseats);
  EXPECT_EQ(never.counters.reseats, 0);
  EXPECT_GT(never.counters.rejected_gate, never.counters.attempts / 2);
  EXPECT_GT(reseated.counters.reseats, 2);
  EXPECT_LE(reseated.counters.reseats, reseated.counters.fixes);
  // A reseat ends a chain of at least reseat_after matches, each refused one before it in that chain.
  int run = 0;
  for (const auto& e : reseated.events) {
    if (e.match.status != MatchStatus::Ok) continue;
    const std::string d = io::match_decision_name(e.decision);
    EXPECT_TRUE(d == "fix" || d == "reseat" || d == "rejected" || d == "edge") << d;
    if (d == "reseat") {
      EXPECT_TRUE(e.accepted);
      EXPECT_GE(e.chain, o.locator.reseat_after);
      EXPECT_GE(run, o.locator.reseat_after - 1);
    }
    run = d == "rejected" || d == "edge" ? run + 1 : 0;
  }
  EXPECT_LT(e_reseat, 0.7 * e_never);
}

// A start 3 m off with a 2 m window: the matches' best candidates lie on the window's border (the
// truth is outside it). They are refused, not used as fixes; the next window is wider, and their
// chains can reseat the filter.
TEST(MfmRun, MatchesOnTheWindowsBorderAreRefusedAndWidenTheWindow) {
  const SimCase c = sim_case(5);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.start.start_xy_m.x() += 3.0;
  o.start.start_sigma_m = 0.5;
  o.locator.match.max_halfwidth_m = 2;
  const auto refused = match::run_mfm(c.rec, c.map, o);
  o.locator.refuse_window_edge = false;
  const auto used = match::run_mfm(c.rec, c.map, o);
  std::printf("[ info     ] refused: %.2f m (%ld fixes, %ld at the edge, %ld reseats); used: %.2f m (%ld fixes)\n",
              rms_error(refused.track, c.rec), refused.counters.fixes, refused.counters.rejected_edge,
              refused.counters.reseats, rms_error(used.track, c.rec), used.counters.fixes);
  EXPECT_GT(refused.counters.rejected_edge, 0);
  long edge = 0, used_at_edge = 0;
  for (const auto& e : refused.events) {
    const std::string d = io::match_decision_name(e.decision);
    if (d == "edge") {
      ++edge;
      EXPECT_TRUE(e.at_edge);
      EXPECT_FALSE(e.accepted);
    }
    if (d == "fix") {
      EXPECT_FALSE(e.at_edge) << e.t_s;  // only a reseat uses a match at the edge
    }
  }
  EXPECT_EQ(edge, refused.counters.rejected_edge);
  // After a miss (refused at the edge, or off the map) the next window is widened, until a window
  // holds a match; a widened window's match joins no chain and reseats nothing.
  int misses = 0;
  long widened = 0;
  for (const auto& e : refused.events) {
    EXPECT_EQ(e.widened, misses >= o.locator.widen_after) << e.t_s;
    widened += e.widened;
    if (e.widened && e.match.status == MatchStatus::Ok) {
      EXPECT_EQ(e.chain, 0) << e.t_s;
      EXPECT_STRNE(io::match_decision_name(e.decision), "reseat") << e.t_s;
    }
    if (e.decision == MatchDecision::Edge || e.match.status == MatchStatus::NoValidCandidate)
      ++misses;
    else if (e.match.status == MatchStatus::Ok)
      misses = 0;
  }
  EXPECT_GT(widened, 0);
  EXPECT_EQ(widened, refused.counters.widened);
  for (const auto& e : used.events) used_at_edge += e.accepted && e.at_edge;
  EXPECT_EQ(used.counters.rejected_edge, 0);
  EXPECT_GT(used_at_edge, 0);
  o.locator.widen_factor = 0.5;  // a narrower window is not a widening
  EXPECT_THROW(match::run_mfm(c.rec, c.map, o), std::invalid_argument);
  o.locator.widen_factor = 2;
  o.locator.widen_after = -1;
  EXPECT_THROW(match::run_mfm(c.rec, c.map, o), std::invalid_argument);
}

// confirm_matches holds the first fix until that many successive matches agree.
TEST(MfmRun, FirstFixWaitsForAConsistentChain) {
  const SimCase c = sim_case(5);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.locator.confirm_matches = 3;
  const auto r = match::run_mfm(c.rec, c.map, o);
  ASSERT_GT(r.counters.fixes, 5);
  EXPECT_GE(r.counters.pending, 2);
  long pending = 0;
  bool first = true;
  for (const auto& e : r.events) {
    if (e.match.status != MatchStatus::Ok) continue;
    if (first && e.accepted) {
      EXPECT_GE(e.chain, 3);
      first = false;
    }
    EXPECT_EQ(e.decision == MatchDecision::Pending, first);
    pending += e.decision == MatchDecision::Pending;
  }
  EXPECT_EQ(pending, r.counters.pending);
  long epochs_pending = 0;
  for (const auto& e : r.track.epochs) epochs_pending += e.match == MatchState::Pending;
  EXPECT_GT(epochs_pending, 0);
  // Bad values are refused.
  o.locator.confirm_matches = 0;
  EXPECT_THROW(match::run_mfm(c.rec, c.map, o), std::invalid_argument);
}

// A map of another area: every candidate leaves the valid map; nothing is guessed.
TEST(MfmRun, ProfileOffTheMapIsSkippedNotGuessed) {
  SimCase c = sim_case(5);
  GridGeometry<double> g;
  g.cell_m = 0.3;
  g.x0_m = 500;
  g.y0_m = 500;
  g.nx = g.ny = 40;
  c.map = map::sample_map_from_field(g, [](const Eigen::Vector2d& p) { return Eigen::Vector3d(p.x(), 20, -40); });
  const auto r = match::run_mfm(c.rec, c.map, options_from_truth(c, match::LocateMode::kAmfmPdr));
  EXPECT_GT(r.counters.attempts, 5);
  EXPECT_EQ(r.counters.fixes, 0);
  EXPECT_EQ(r.counters.no_valid_candidate, r.counters.attempts);
  const auto p = match::run_mfm(c.rec, c.map, options_from_truth(c, match::LocateMode::kPdr));
  ASSERT_EQ(r.track.epochs.size(), p.track.epochs.size());
  EXPECT_EQ(r.track.epochs.back().p_n_m, p.track.epochs.back().p_n_m);  // the PDR alone
}

TEST(MfmRun, BadInputIsRefused) {
  SimCase c = sim_case(5);
  auto o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  o.locator.match_interval_m = 0;
  EXPECT_THROW(match::run_mfm(c.rec, c.map, o), std::invalid_argument);
  o = options_from_truth(c, match::LocateMode::kAmfmPdr);
  EXPECT_THROW(match::run_mfm(c.rec, map::MagneticMap(), o), std::invalid_argument);  // no cells
  c.rec.mag_uT.clear();
  EXPECT_THROW(match::run_mfm(c.rec, c.map, o), std::invalid_argument);
}

}  // namespace

namespace {

// Real data (floor 0, route 02): repetition 01 located from its first landmark's position with no
// heading at all, on the map of repetitions 02-03 of the route. The single hypothesis cannot know
// where the walk goes; the bank of twelve start headings (hypothesis_bank.hpp) converges and stays
// within a few metres at the landmarks, far under the PDR's error with the phone's own heading.
TEST(MfmRun, RealWalkWithoutAHeadingIsFoundByTheBank) {
  MFM_REQUIRE_DATA(data, "ipin2023_track3/logs");
  io::GetSensorDataOptions opt;
  opt.origin = {49.46115181, 11.11114911, 0.0};
  const auto log = [&](int rep) {
    return io::import_getsensordata(data / ("IPIN2023_T3_TrainingTrial02_repetition0" + std::to_string(rep) + ".txt.gz"),
                                    opt);
  };
  map::BuildMapOptions bo;
  bo.poses.source = map::PoseSource::kLandmarks;
  bo.bias = map::BiasMode::kZero;
  const map::MagneticMap m = map::build_map({{"r02", log(2)}, {"r03", log(3)}}, bo);
  const io::Recording rec = log(1);
  ASSERT_GE(rec.landmarks.size(), 8u);

  match::MfmRunOptions o;
  o.threads = 1;
  o.start.start_time_s = rec.landmarks.front().t_s;
  o.start.start_xy_m = rec.landmarks.front().p_n_m;
  o.start.start_sigma_m = 1.0;
  o.locator.match.min_valid_fraction = 0.5;
  const auto rms_at_landmarks = [&](const match::MfmRunResult& r) {
    io::Trajectory traj;
    for (const auto& e : r.track.epochs) {
      traj.t_s.push_back(e.t_s);
      traj.p_n_m.push_back(e.p_n_m.head<2>());
    }
    double s = 0;
    int n = 0;
    for (const auto& l : rec.landmarks) {
      Eigen::Vector2d p;
      if (!eval::position_at(traj, l.t_s, &p)) continue;
      s += (p - l.p_n_m).squaredNorm();
      ++n;
    }
    EXPECT_GE(n, 8);
    return std::sqrt(s / n);
  };
  o.locator.mode = LocateMode::kPdr;
  const double pdr = rms_at_landmarks(match::run_mfm(rec, m, o));  // the phone's heading, 20 deg prior

  o.locator.mode = LocateMode::kAmfmPdr;
  o.start.heading_source = pdr::HeadingSource::None;
  o.hypotheses = 12;
  const match::MfmRunResult bank = match::run_mfm(rec, m, o);
  EXPECT_EQ(bank.track.heading_source, "none");
  EXPECT_EQ(bank.hypotheses, 12);
  ASSERT_TRUE(std::isfinite(bank.converged_at_s));
  EXPECT_TRUE(bank.track.epochs.back().converged);
  const double found = rms_at_landmarks(bank);
  EXPECT_LT(found, 3.0);  // 2.4 m
  EXPECT_LT(found, 0.5 * pdr) << "PDR " << pdr;  // the PDR: 17.9 m

  // No position either: the Wi-Fi start. The map holds the survey walks' scans as fingerprints
  // (repetition 03 is another phone), the walk's scan nearest its first landmark fixes it, and the
  // field does the rest.
  EXPECT_GT(m.meta.wifi.fingerprints.size(), 30u);
  match::MfmRunOptions w = o;
  w.start.position_known = false;
  w.start.heading_source = pdr::HeadingSource::Auto;
  w.hypotheses = 0;
  const match::MfmRunResult wifi = match::run_mfm(rec, m, w);
  ASSERT_TRUE(wifi.wifi_fix.has_value()) << wifi.wifi_none_reason;
  const double fix_error = (wifi.wifi_fix->p_n_m - rec.landmarks.front().p_n_m).norm();
  EXPECT_LT(fix_error, 8.0);  // 2.4 m
  EXPECT_LT(std::abs(wifi.wifi_scan_t_s - rec.landmarks.front().t_s), 2.5);  // a scan every 4 s
  EXPECT_LT(wifi.start_sigma_m, 10.0);
  EXPECT_GT(wifi.wifi_observations, 3);  // the later scans weighed the hypotheses
  ASSERT_TRUE(std::isfinite(wifi.seeded_at_s));
  ASSERT_TRUE(std::isfinite(wifi.converged_at_s));
  const double wifi_rms = rms_at_landmarks(wifi);
  std::printf("Wi-Fi fix %.2f m off (sigma %.2f m); RMS at the landmarks %.2f m (PDR from the landmark %.2f m)\n", fix_error,
              wifi.start_sigma_m, wifi_rms, pdr);
  EXPECT_LT(wifi_rms, 3.0);  // 1.0 m
  // Without Wi-Fi the same call searches the whole map.
  w.wifi = false;
  EXPECT_GT(match::run_mfm(rec, m, w).start_sigma_m, 20.0);
}

}  // namespace
