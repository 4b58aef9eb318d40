// The bank of start hypotheses (hypothesis_bank.hpp) on the core Locator's simulated walk
// (locator_test_walk.hpp: two laps of a circle on the synthetic field): from the right position
// with no heading at all, and with a compass 40 deg off, it converges onto the truth and stays
// there; its sigma covers the spread while it has not converged; from a displaced start and from
// anywhere on the map (position seeding) likewise; coarse position observations weigh the
// hypotheses and the seeds; bad parameters are refused.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "core/locator_test_walk.hpp"
#include "core/scalars.hpp"
#include "mfm/hypothesis_bank.hpp"

namespace {

using locator_test::Sample;
using locator_test::SimWalk;

template <class T>
class HypothesisBank : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(HypothesisBank, Scalars);

template <class T>
using Bank = mfm::HypothesisBank<T>;

template <class T>
mfm::LocatorParams<T> amfm_params() {
  mfm::LocatorParams<T> p;
  p.mode = mfm::LocateMode::kAmfmPdr;
  return p;
}

/// The start: true position (1 m sigma) at 9 s, heading `heading_rad` with `sigma_rad`.
template <class T>
mfm::LocatorStart<T> start_at(const SimWalk& w, double heading_rad, double sigma_rad) {
  mfm::LocatorStart<T> s;
  s.t_s = 9.0;
  s.p_xy_m = w.start_xy_m().cast<T>();
  s.sigma_m = T(1);
  s.heading_rad = T(heading_rad);
  s.heading_sigma_rad = T(sigma_rad);
  s.heading_at_alignment = false;
  return s;
}

/// A map valid on a ring corridor 3 m wide along the walk's circle only (as a building's: the walk
/// fits anywhere along it, turned about the centre; the field decides).
template <class T>
TestMap<T> ring_corridor_map(const SimWalk& w) {
  TestMap<T> map;
  for (int iy = 0; iy < map.g.ny; ++iy)
    for (int ix = 0; ix < map.g.nx; ++ix) {
      const double r = (map.g.cell_centre_m(ix, iy).template cast<double>() - w.centre).norm();
      map.valid[static_cast<std::size_t>(map.g.linear_index(ix, iy))] = std::abs(r - w.radius_m) <= 1.5 ? 1 : 0;
    }
  return map;
}

/// Nothing known: the map's centre with its half-diagonal as sigma (k_sigma covers every cell), no heading.
template <class T>
mfm::LocatorStart<T> anywhere_on(const SimWalk& w, const TestMap<T>& map) {
  mfm::LocatorStart<T> start = start_at<T>(w, 0.0, kPiD);
  const auto& g = map.g;
  const mfm::Vec2<T> lo(g.x0_m, g.y0_m), hi = lo + g.cell_m * mfm::Vec2<T>(T(g.nx - 1), T(g.ny - 1));
  start.p_xy_m = T(0.5) * (lo + hi);
  start.sigma_m = T(0.5) * (hi - lo).norm();
  return start;
}

struct BankRun {
  std::vector<double> t, err, sigma, heading;
  std::vector<Eigen::Vector2d> p;
  std::vector<int> hypotheses;
  std::vector<bool> converged;
  long events = 0;
};

template <class B>
BankRun run(B& bank, const SimWalk& w, const std::vector<Sample>& samples) {
  BankRun o;
  typename B::Epoch e;
  typename B::Event ev;
  for (const Sample& s : samples) {
    locator_test::push(bank, s);
    while (bank.pop_epoch(&e)) {
      Eigen::Vector2d truth;
      double yaw = 0;
      w.truth(e.t_s, &truth, &yaw);
      o.t.push_back(e.t_s);
      o.err.push_back((e.p_n_m.template head<2>().template cast<double>() - truth).norm());
      o.sigma.push_back(double(e.sigma_m));
      o.heading.push_back(double(e.heading_rad));
      o.p.push_back(e.p_n_m.template head<2>().template cast<double>());
      o.hypotheses.push_back(e.hypotheses);
      o.converged.push_back(e.converged);
    }
    while (bank.pop_event(&ev)) {
      EXPECT_GE(ev.hypothesis, 0);
      ++o.events;
    }
  }
  return o;
}

double rms_from(const BankRun& o, double t0) {
  double s = 0;
  int n = 0;
  for (std::size_t i = 0; i < o.t.size(); ++i)
    if (o.t[i] >= t0) {
      s += o.err[i] * o.err[i];
      ++n;
    }
  return n > 0 ? std::sqrt(s / n) : INFINITY;
}

/// `made` >= 0: the hypotheses alive at the start. `covered`: the share of the epochs before
/// convergence whose error 3 sigma + 1 m covers (a spread of seeds over the map leaves the
/// truth's own hypothesis light at first, and the mean far from it: sigma is then the spread's).
void expect_converges_onto_the_truth(const BankRun& o, double converged_at_s, int made, double covered = 1.0) {
  ASSERT_GT(o.t.size(), 800u);
  if (made >= 0) {
    EXPECT_EQ(o.hypotheses.front(), made);
  }
  ASSERT_TRUE(std::isfinite(converged_at_s));
  EXPECT_LT(converged_at_s, 60.0);  // within the first lap (43 s of walking)
  // From convergence on it stays there: the second lap within the paper's metre.
  EXPECT_LT(rms_from(o, 55.0), 1.0);
  EXPECT_TRUE(o.converged.back());
  EXPECT_LE(o.hypotheses.back(), 2);
  // While the hypotheses disagree, sigma covers the error (the spread is in it).
  int before = 0, inside = 0;
  for (std::size_t i = 0; i < o.t.size(); ++i)
    if (o.t[i] < converged_at_s && o.t[i] > 10.0) {
      ++before;
      inside += o.err[i] < 3.0 * o.sigma[i] + 1.0 ? 1 : 0;
      if (covered >= 1.0) {
        EXPECT_LT(o.err[i], 3.0 * o.sigma[i] + 1.0) << o.t[i];
      }
    }
  EXPECT_GE(inside, covered * before) << inside << " of " << before << " epochs before convergence";
}

// Position known, heading not at all: twelve headings, the field picks the right one.
TYPED_TEST(HypothesisBank, ConvergesFromAnUnknownHeading) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  bp.hypotheses = 12;
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(),
                                        start_at<T>(w, w.start_heading_rad() + 100 * kDeg, kPiD));
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  EXPECT_EQ(bank->live_count(), 12);
  const BankRun o = run(*bank, w, w.samples());
  EXPECT_GT(o.events, 12 * 5);
  EXPECT_GT(bank->rounds(), 5);
  expect_converges_onto_the_truth(o, bank->converged_at_s(), 12);
  // The winner's heading is the walk's (the device's y axis along the walk: heading = yaw).
  T psi = 0;
  ASSERT_TRUE(bank->best().pdr().heading_rad(&psi));
  Eigen::Vector2d p_end;
  double yaw_end = 0;
  w.truth(o.t.back(), &p_end, &yaw_end);
  EXPECT_LT(std::abs(mfm::wrap_pi(double(psi) - yaw_end)), 10 * kDeg);
}

// A compass 40 deg off with a 20 deg sigma: the prior keeps the five headings within 60 deg of it
// (those further are below the prune threshold), and the one 30 deg from it wins.
TYPED_TEST(HypothesisBank, ConvergesFromACompassFortyDegreesOff) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(),
                                        start_at<T>(w, w.start_heading_rad() - 40 * kDeg, 20 * kDeg));
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  EXPECT_EQ(bank->live_count(), 5);
  const BankRun o = run(*bank, w, w.samples());
  expect_converges_onto_the_truth(o, bank->converged_at_s(), 5);
}

// Lost by the step scale: with a band of 1 % (far tighter than the default 30 %, so that the walk's
// own scale estimate leaves it) the converged best is re-spread with copies whose scale starts over
// at 1, once (the copies inherit that it was done), and the bank still converges onto the truth;
// with the rule off nothing is re-spread.
TYPED_TEST(HypothesisBank, AStepScaleOutsideItsBandReSpreadsTheBest) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  bp.lost_scale_deviation = T(0);
  auto off = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(),
                                       start_at<T>(w, w.start_heading_rad() - 40 * kDeg, 20 * kDeg));
  ASSERT_TRUE(off->is_valid()) << off->invalid_reason();
  // The first 70 s: convergence (by ~40 s), the re-spread and the second lap's first half.
  std::vector<Sample> samples;
  for (const Sample& x : w.samples())
    if (x.t_s < 70.0) samples.push_back(x);
  const BankRun o_off = run(*off, w, samples);
  EXPECT_EQ(off->respreads(), 0);
  bp.lost_scale_deviation = T(0.01);
  auto tight = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(),
                                         start_at<T>(w, w.start_heading_rad() - 40 * kDeg, 20 * kDeg));
  const BankRun o = run(*tight, w, samples);
  EXPECT_EQ(tight->respreads(), 1);
  ASSERT_TRUE(std::isfinite(off->converged_at_s()));
  EXPECT_LT(rms_from(o_off, 55.0), 1.0);
  EXPECT_TRUE(o.converged.back());
  EXPECT_LT(rms_from(o, 55.0), 1.0);
}

// The tracking map: the hypotheses match on it while the bank has converged. The same map as
// both changes nothing; a flat field (same grid) as the tracking map leaves the converged best
// without fixes, so it is lost and re-spread (and found again on the first map); another grid is
// refused.
TYPED_TEST(HypothesisBank, MatchesOnTheTrackMapOnceConverged) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map, flat(true);
  mfm::HypothesisBankParams<T> bp;
  const auto start = start_at<T>(w, w.start_heading_rad() - 40 * kDeg, 20 * kDeg);
  auto plain = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  // The first 60 s: convergence (by ~40 s) and some tracking after it.
  std::vector<Sample> samples;
  for (const Sample& x : w.samples())
    if (x.t_s < 60.0) samples.push_back(x);
  const BankRun o_plain = run(*plain, w, samples);
  ASSERT_TRUE(std::isfinite(plain->converged_at_s()));
  auto same = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(same->set_track_map(map.view()));
  const BankRun o_same = run(*same, w, samples);
  ASSERT_EQ(o_same.p.size(), o_plain.p.size());
  for (std::size_t i = 0; i < o_plain.p.size(); ++i) ASSERT_EQ(o_same.p[i], o_plain.p[i]) << i;
  EXPECT_EQ(plain->respreads(), 0);
  auto on_flat = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(on_flat->set_track_map(flat.view()));
  std::vector<Sample> first50;  // converged by ~40 s; four attempts on the flat map within 10 s
  for (const Sample& x : samples)
    if (x.t_s < 50.0) first50.push_back(x);
  run(*on_flat, w, first50);
  EXPECT_GE(on_flat->respreads(), 1);
  mfm::GridGeometry<T> other = map.g;
  other.nx -= 1;
  const mfm::GridMapView<T> other_view(other, map.field.data(), map.valid.data());
  EXPECT_FALSE(plain->set_track_map(other_view));
}

/// The scout's epochs before the seeds: no hypotheses, and without a compass the start position
/// with no heading; then the seeds, all alive at first.
void expect_scout_then_seeds(const BankRun& o, double seeded_at_s, int seeds, const Eigen::Vector2d& start_xy) {
  ASSERT_TRUE(std::isfinite(seeded_at_s));
  ASSERT_GE(seeds, 1);
  bool seen_scout = false, seen_seeds = false;
  for (std::size_t i = 0; i < o.t.size(); ++i) {
    if (o.t[i] < seeded_at_s - 1e-9) {
      seen_scout = true;
      EXPECT_EQ(o.hypotheses[i], 0) << o.t[i];
      EXPECT_FALSE(std::isfinite(o.heading[i])) << o.t[i];
      EXPECT_LT((o.p[i] - start_xy).norm(), 1e-3) << o.t[i];
    } else if (!seen_seeds) {  // the seeds' first attempts (at once) may have pruned a few
      seen_seeds = true;
      EXPECT_GE(o.hypotheses[i], 1) << o.t[i];
      EXPECT_LE(o.hypotheses[i], seeds) << o.t[i];
    }
  }
  EXPECT_TRUE(seen_scout);
  EXPECT_TRUE(seen_seeds);
}

// Position displaced 5 m (sigma 5 m), no heading: the first 8 m of profile searched within 15 m
// and every heading seed the bank; it converges onto the truth.
TYPED_TEST(HypothesisBank, SeedsADisplacedStartWithoutAHeading) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  bp.acquisition = mfm::SeedAcquisition::Tiles;
  bp.seeds = 8;  // the test's cost (sanitizer builds); the library's default is 24
  mfm::LocatorStart<T> start = start_at<T>(w, 0.0, kPiD);
  start.p_xy_m += mfm::Vec2<T>(T(3), T(-4));
  start.sigma_m = T(5);
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  EXPECT_TRUE(bank->seeding());
  EXPECT_EQ(bank->live_count(), 1);  // the scout
  const BankRun o = run(*bank, w, w.samples());
  EXPECT_GT(bank->seed_tiles(), 100);
  expect_scout_then_seeds(o, bank->seeded_at_s(), bank->seeds_made(), start.p_xy_m.template cast<double>());
  expect_converges_onto_the_truth(o, bank->converged_at_s(), -1, 0.9);
}

// Nothing known: the whole map (its centre, the half-diagonal as sigma), no heading. The map is
// a ring corridor 3 m wide along the walk's circle (as a building's: the walk fits anywhere
// along it, turned about the centre; the field decides), which keeps the search's cost low.
TYPED_TEST(HypothesisBank, SeedsAStartAnywhereOnTheMap) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map = ring_corridor_map<T>(w);
  mfm::HypothesisBankParams<T> bp;
  bp.acquisition = mfm::SeedAcquisition::Tiles;
  bp.seeds = 8;
  const mfm::LocatorStart<T> start = anywhere_on<T>(w, map);
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  const BankRun o = run(*bank, w, w.samples());
  expect_scout_then_seeds(o, bank->seeded_at_s(), bank->seeds_made(), start.p_xy_m.template cast<double>());
  expect_converges_onto_the_truth(o, bank->converged_at_s(), -1, 0.9);
}

/// The particles' epochs before they converge: no hypotheses, the error within 3 sigma + 1 m on
/// `covered` of them; then one hypothesis, converged onto the truth.
void expect_particles_then_one(const BankRun& o, double seeded_at_s, int seeds, double covered) {
  ASSERT_TRUE(std::isfinite(seeded_at_s));
  EXPECT_EQ(seeds, 1);
  int before = 0, inside = 0;
  for (std::size_t i = 0; i < o.t.size(); ++i) {
    if (o.t[i] < seeded_at_s) {
      EXPECT_EQ(o.hypotheses[i], 0) << o.t[i];
      if (o.t[i] > 10.0) {
        ++before;
        inside += o.err[i] < 3.0 * o.sigma[i] + 1.0 ? 1 : 0;
      }
    } else {
      EXPECT_EQ(o.hypotheses[i], 1) << o.t[i];
    }
  }
  EXPECT_GE(inside, covered * before) << inside << " of " << before << " epochs before the particles converged";
}

// The particle acquisition (the default) from a start displaced 5 m (sigma 5 m) with no heading:
// the particles over the valid cells within 15 m and the whole circle converge along the walk, the
// one hypothesis made there follows their pose fixes onto the truth (or, with particle_tracking
// off, its own matches); the filter is deterministic.
TYPED_TEST(HypothesisBank, ParticlesAcquireADisplacedStartWithoutAHeading) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  EXPECT_EQ(bp.acquisition, mfm::SeedAcquisition::Particles);
  // The test's cost (sanitizer builds); the library's default is 16384. With 4096 the float run
  // converged 16 m off at 24 s once the PDR's regular-gait rule (docs/pdr.md) changed the walk's
  // start: an acquisition at the margin of its particle count.
  bp.particle.particles = 8192;
  mfm::LocatorStart<T> start = start_at<T>(w, 0.0, kPiD);
  start.p_xy_m += mfm::Vec2<T>(T(3), T(-4));
  start.sigma_m = T(5);
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  ASSERT_NE(bank->particles(), nullptr);
  EXPECT_EQ(bank->particles()->size(), bp.particle.particles);
  EXPECT_GT(bank->particles()->cells(), 1000);
  const BankRun o = run(*bank, w, w.samples());
  EXPECT_EQ(bank->seed_tiles(), 0);
  EXPECT_GE(bank->particles()->walked_m(), double(bp.particle.min_walk_m));
  // The particles track (the default): their pose fixes the filter every 2 m, no DTW attempt.
  EXPECT_GT(bank->particle_fixes(), 20);
  EXPECT_EQ(o.events, 0);
  expect_particles_then_one(o, bank->seeded_at_s(), bank->seeds_made(), 0.9);
  expect_converges_onto_the_truth(o, bank->converged_at_s(), -1, 0.9);
  auto again = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  const BankRun o2 = run(*again, w, w.samples());
  ASSERT_EQ(o2.p.size(), o.p.size());
  for (std::size_t i = 0; i < o.p.size(); ++i) ASSERT_EQ(o2.p[i], o.p[i]) << i;
  // The particles only acquire: the hypothesis matches from there (DTW attempts, no particle fix).
  bp.particle_tracking = false;
  auto acquire = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  const BankRun o3 = run(*acquire, w, w.samples());
  EXPECT_EQ(acquire->particle_fixes(), 0);
  EXPECT_GT(o3.events, 20);
  expect_converges_onto_the_truth(o3, acquire->converged_at_s(), -1, 0.9);
}

// Nothing known (the whole ring corridor of SeedsAStartAnywhereOnTheMap, no heading): the
// particles find the walk's place and turn, and Wi-Fi-like fixes (2 m off, sigma 3 m) weigh them.
TYPED_TEST(HypothesisBank, ParticlesAcquireAStartAnywhereOnTheMap) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map = ring_corridor_map<T>(w);
  mfm::HypothesisBankParams<T> bp;
  bp.particle.particles = 4096;
  const mfm::LocatorStart<T> start = anywhere_on<T>(w, map);
  auto bank = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  ASSERT_TRUE(bank->is_valid()) << bank->invalid_reason();
  const BankRun o = run(*bank, w, w.samples());
  expect_particles_then_one(o, bank->seeded_at_s(), bank->seeds_made(), 0.9);
  expect_converges_onto_the_truth(o, bank->converged_at_s(), -1, 0.9);
  // The observations weigh the particles (not kept for seeds).
  auto observed = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  typename Bank<T>::Epoch e;
  typename Bank<T>::Event ev;
  double next = 11.0;
  int pushed = 0;
  for (const Sample& s : w.samples()) {
    if (s.t_s > 40.0) break;
    if (s.t_s >= next && observed->scouting()) {
      Eigen::Vector2d truth;
      double yaw = 0;
      w.truth(s.t_s, &truth, &yaw);
      observed->push_position_observation((truth + Eigen::Vector2d(2.0, 0.0)).cast<T>(), T(3));
      ++pushed;
      next += 2.0;
    }
    locator_test::push(*observed, s);
    while (observed->pop_epoch(&e) || observed->pop_event(&ev)) {
    }
  }
  EXPECT_EQ(observed->observations_used(), pushed);
  ASSERT_TRUE(std::isfinite(observed->seeded_at_s()));
  EXPECT_LE(observed->seeded_at_s(), bank->seeded_at_s());
}

// Coarse position observations (a Wi-Fi fix every 2 s, 2 m off the truth, sigma 3 m) weigh the
// hypotheses: twelve headings from the right position thin out faster than on the field alone
// (one left at 19.0 s against 23.4 s), and the best stays at the truth; kept by a scout (a
// displaced start), they weigh its seeds, and its best is at the truth.
TYPED_TEST(HypothesisBank, PositionObservationsWeighTheHypotheses) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  mfm::HypothesisBankParams<T> bp;
  const mfm::LocatorStart<T> start = start_at<T>(w, 0.0, kPiD);
  auto field = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  auto both = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), start);
  const auto observe = [&](Bank<T>& b, double t) {
    Eigen::Vector2d truth;
    double yaw = 0;
    w.truth(t, &truth, &yaw);
    b.push_position_observation((truth + Eigen::Vector2d(2.0, 0.0)).cast<T>(), T(3));
  };
  typename Bank<T>::Epoch e;
  typename Bank<T>::Event ev;
  double next = 11.0, field_one_s = INFINITY, both_one_s = INFINITY;
  int pushed = 0;
  for (const Sample& s : w.samples()) {
    if (s.t_s > 24.0) break;
    if (field->live_count() == 1 && !std::isfinite(field_one_s)) field_one_s = s.t_s;
    if (both->live_count() == 1 && !std::isfinite(both_one_s)) both_one_s = s.t_s;
    if (s.t_s >= next) {
      observe(*both, s.t_s);
      ++pushed;
      next += 2.0;
    }
    locator_test::push(*field, s);
    locator_test::push(*both, s);
    while (field->pop_epoch(&e) || field->pop_event(&ev)) {
    }
    while (both->pop_epoch(&e) || both->pop_event(&ev)) {
    }
  }
  EXPECT_EQ(both->observations_used(), pushed);
  EXPECT_EQ(field->observations_used(), 0);
  std::printf("one hypothesis left at %.2f s with the observations, %.2f s without\n", both_one_s, field_one_s);
  EXPECT_LT(both_one_s, field_one_s - 1.0) << "the observations did not thin the bank";
  Eigen::Vector2d truth;
  double yaw = 0;
  w.truth(24.0, &truth, &yaw);
  EXPECT_LT((both->best().pose().p_n_m.template head<2>().template cast<double>() - truth).norm(), 2.0);

  // A displaced start (sigma 5 m, no heading): the scout keeps the observations for its seeds.
  bp.acquisition = mfm::SeedAcquisition::Tiles;
  bp.seeds = 8;
  mfm::LocatorStart<T> displaced = start;
  displaced.p_xy_m += mfm::Vec2<T>(T(3), T(-4));
  displaced.sigma_m = T(5);
  auto seeded = std::make_unique<Bank<T>>(amfm_params<T>(), bp, map.view(), displaced);
  next = 11.0;
  for (const Sample& s : w.samples()) {
    if (s.t_s > 40.0) break;  // two thirds of the first lap
    if (s.t_s >= next) {
      observe(*seeded, s.t_s);
      next += 2.0;
    }
    locator_test::push(*seeded, s);
    while (seeded->pop_epoch(&e) || seeded->pop_event(&ev)) {
    }
  }
  ASSERT_TRUE(std::isfinite(seeded->seeded_at_s()));
  EXPECT_GT(seeded->observations_used(), 1);
  w.truth(40.0, &truth, &yaw);
  EXPECT_LT((seeded->best().pose().p_n_m.template head<2>().template cast<double>() - truth).norm(), 2.0);
}

TYPED_TEST(HypothesisBank, RefusesBadParameters) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  const auto start = start_at<T>(w, 0.0, kPiD);
  mfm::HypothesisBankParams<T> bp;
  const auto valid = [&](const mfm::LocatorParams<T>& p, const mfm::HypothesisBankParams<T>& b) {
    return std::make_unique<Bank<T>>(p, b, map.view(), start)->is_valid();  // large: on the heap
  };
  bp.hypotheses = Bank<T>::kMaxHypotheses + 1;
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  bp.hypotheses = 0;
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  bp = mfm::HypothesisBankParams<T>();
  bp.evidence_dof_per_m = T(0);
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  bp = mfm::HypothesisBankParams<T>();
  bp.lost_scale_deviation = T(-0.1);
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  bp = mfm::HypothesisBankParams<T>();
  bp.seeds = 0;
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  bp = mfm::HypothesisBankParams<T>();
  bp.seed_profile_m = T(-1);
  EXPECT_FALSE(valid(amfm_params<T>(), bp));
  auto wide = start;
  wide.sigma_m = std::numeric_limits<T>::infinity();
  EXPECT_FALSE(std::make_unique<Bank<T>>(amfm_params<T>(), mfm::HypothesisBankParams<T>(), map.view(), wide)->is_valid());
  EXPECT_TRUE(valid(amfm_params<T>(), mfm::HypothesisBankParams<T>()));
  mfm::LocatorParams<T> pdr;
  pdr.mode = mfm::LocateMode::kPdr;
  const auto b = std::make_unique<Bank<T>>(pdr, mfm::HypothesisBankParams<T>(), map.view(), start);
  ASSERT_FALSE(b->is_valid());
  EXPECT_STREQ(b->invalid_reason(), "the bank needs a matching mode");
}

}  // namespace
