// The core Locator (locator.hpp) alone, for float and double: a simulated walk (locator_test_walk.hpp)
// pushed sample by sample end to end in each mode; the per-sample path allocates nothing after
// the warm-up; the candidate search gives the same output on one worker and on four threads.

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>
#include <thread>
#include <vector>

#include "core/locator_test_walk.hpp"
#include "mfm/locator.hpp"

// Every heap allocation of the process is counted while `g_count_allocations` is set (the test
// binary's own operator new; the Locator must never reach it on the per-sample path).
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace

// GCC pairs the replaced operator new with the free() below once it inlines both (a false
// -Wmismatched-new-delete: they are the same allocator).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  if (g_count_allocations.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace {

using locator_test::Sample;
using locator_test::SimWalk;

template <class T>
class Locator : public ::testing::Test {};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(Locator, Scalars);

template <class T>
using Loc = mfm::Locator<T>;

template <class T>
mfm::LocatorParams<T> params(mfm::LocateMode mode) {
  mfm::LocatorParams<T> p;
  p.mode = mode;
  return p;
}

/// The start: true position (1 m sigma), heading 8 deg off with a 10 deg sigma, at 9 s.
template <class T>
mfm::LocatorStart<T> start_of(const SimWalk& w) {
  mfm::LocatorStart<T> s;
  s.t_s = 9.0;
  s.p_xy_m = w.start_xy_m().cast<T>();
  s.sigma_m = T(1);
  s.heading_rad = T(w.start_heading_rad() + 8 * kDeg);
  s.heading_sigma_rad = T(10 * kDeg);
  return s;
}

struct RunOutput {
  std::vector<Eigen::Vector2d> p;  ///< output positions
  std::vector<double> t;
  std::vector<double> err;         ///< their errors against the truth [m]
  long events = 0;
  mfm::LocatorCounters counters;
};

using locator_test::push;

/// Pushes every sample into `loc`, draining epochs and events after each push.
template <class L>
RunOutput run(L& loc, const SimWalk& w, const std::vector<Sample>& samples) {
  RunOutput o;
  typename L::Epoch e;
  typename L::Event ev;
  for (const Sample& s : samples) {
    push(loc, s);
    while (loc.pop_epoch(&e)) {
      Eigen::Vector2d truth;
      double yaw = 0;
      w.truth(e.t_s, &truth, &yaw);
      o.t.push_back(e.t_s);
      o.p.push_back(e.p_n_m.template head<2>().template cast<double>());
      o.err.push_back((o.p.back() - truth).norm());
    }
    while (loc.pop_event(&ev)) ++o.events;
  }
  o.counters = loc.counters();
  return o;
}

double rms(const std::vector<double>& e, std::size_t from) {
  double s = 0;
  for (std::size_t i = from; i < e.size(); ++i) s += e[i] * e[i];
  return std::sqrt(s / double(e.size() - from));
}

// End to end on the core alone: the PDR drifts (wrong step length, wrong start heading); the
// paper's modes with feedback bring the walk back onto the truth; the Mfm mode leaves the PDR
// inside untouched and offsets the output.
TYPED_TEST(Locator, LocatesASimulatedWalkInEveryMode) {
  using T = TypeParam;
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  double pdr_rms = 0;
  for (auto mode : {mfm::LocateMode::kPdr, mfm::LocateMode::kMfm, mfm::LocateMode::kMfmPdr, mfm::LocateMode::kAmfmPdr}) {
    auto loc = std::make_unique<Loc<T>>(params<T>(mode), map.view(), start_of<T>(w));
    ASSERT_TRUE(loc->is_valid()) << loc->invalid_reason();
    const RunOutput o = run(*loc, w, samples);
    ASSERT_TRUE(loc->started());
    EXPECT_NEAR(loc->start_time_s(), 9.0, 0.011);
    ASSERT_GT(o.err.size(), 800u);  // 10 Hz over 91 s
    const double r = rms(o.err, o.err.size() / 2);  // the second lap
    if (mode == mfm::LocateMode::kPdr) {
      pdr_rms = r;
      EXPECT_EQ(o.events, 0);
      EXPECT_GT(pdr_rms, 2.0);  // the walk needs the matching (2.6-2.7 m on the second lap)
      continue;
    }
    EXPECT_EQ(o.events, o.counters.attempts);
    EXPECT_GT(o.counters.attempts, 30);
    EXPECT_GT(o.counters.fixes, 10);
    EXPECT_LT(r, 0.5 * pdr_rms) << int(mode);
    if (mode == mfm::LocateMode::kAmfmPdr) {
      EXPECT_LT(r, 1.0);
    }
  }
}

// Before the start and with bad parameters the Locator says so, never guesses.
TYPED_TEST(Locator, RefusesBadParametersAndAnEmptyMap) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  auto p = params<T>(mfm::LocateMode::kAmfmPdr);
  p.match_interval_m = T(0);
  auto bad = std::make_unique<Loc<T>>(p, map.view(), start_of<T>(w));
  EXPECT_FALSE(bad->is_valid());
  EXPECT_NE(bad->invalid_reason(), nullptr);
  EXPECT_EQ(bad->push_acc(0.0, mfm::Vec3<T>::Zero()), mfm::SamplePush::NotFinite);
  auto no_map = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), mfm::GridMapView<T>(), start_of<T>(w));
  EXPECT_FALSE(no_map->is_valid());
  auto pdr_only = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kPdr), mfm::GridMapView<T>(), start_of<T>(w));
  EXPECT_TRUE(pdr_only->is_valid());
  EXPECT_FALSE(pdr_only->started());
  EXPECT_EQ(pdr_only->push_mag(std::nan(""), mfm::Vec3<T>::Zero()), mfm::SamplePush::NotFinite);
  EXPECT_EQ(pdr_only->push_mag(2.0, mfm::Vec3<T>::Zero()), mfm::SamplePush::Accepted);
  EXPECT_EQ(pdr_only->push_mag(1.0, mfm::Vec3<T>::Zero()), mfm::SamplePush::NotIncreasing);
  EXPECT_EQ(pdr_only->push_mag(3.0, mfm::Vec3<T>(T(0), T(0), T(-1.5e4))), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(pdr_only->push_mag(-2e10, mfm::Vec3<T>::Zero()), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(pdr_only->push_acc(3.0, mfm::Vec3<T>(T(1e30), T(0), T(0))), mfm::SamplePush::OutOfRange);
  EXPECT_EQ(pdr_only->push_mag(3.0, mfm::Vec3<T>(T(0), T(0), T(-9e3))), mfm::SamplePush::Accepted);
}

// reseed() moves a started walk onto another pose (the HypothesisBank's re-spread): before the
// start it refuses; after, the position and heading are the given ones with the given sigmas, and
// the matching carries on from there (a walk reseeded 4 m and 30 deg off comes back onto the truth).
TYPED_TEST(Locator, ReseedMovesTheWalkAndTheMatchingBringsItBack) {
  using T = TypeParam;
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  auto loc = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), map.view(), start_of<T>(w));
  EXPECT_FALSE(loc->reseed(mfm::Vec2<T>::Zero(), T(1), T(0), T(0.1)));  // not started
  RunOutput o;
  std::size_t i = 0;
  typename Loc<T>::Epoch e;
  typename Loc<T>::Event ev;
  for (; i < samples.size() && samples[i].t_s < 40.0; ++i) {
    push(*loc, samples[i]);
    while (loc->pop_epoch(&e)) {
    }
    while (loc->pop_event(&ev)) {
    }
  }
  ASSERT_TRUE(loc->started());
  const auto before = loc->pose();
  const mfm::Vec2<T> moved = before.p_n_m.template head<2>() + mfm::Vec2<T>(T(4), T(0));
  const T turned = mfm::wrap_pi(before.heading_rad + T(30 * kDeg));
  ASSERT_TRUE(loc->reseed(moved, T(2), turned, T(15 * kDeg)));
  const auto after = loc->pose();
  EXPECT_NEAR((after.p_n_m.template head<2>() - moved).norm(), 0.0, 1e-4);
  EXPECT_NEAR(double(mfm::wrap_pi(after.heading_rad - turned)), 0.0, 1e-4);
  EXPECT_NEAR(double(after.sigma_m), 2.0, 0.05);
  EXPECT_NEAR(double(after.heading_sigma_rad), 15 * kDeg, 0.5 * kDeg);
  for (; i < samples.size(); ++i) {
    push(*loc, samples[i]);
    while (loc->pop_epoch(&e)) {
      Eigen::Vector2d truth;
      double yaw = 0;
      w.truth(e.t_s, &truth, &yaw);
      o.t.push_back(e.t_s);
      o.err.push_back((e.p_n_m.template head<2>().template cast<double>() - truth).norm());
    }
    while (loc->pop_event(&ev)) {
    }
  }
  ASSERT_GT(o.err.size(), 400u);
  // It was moved: the reseeded pose is more than 3 m off the truth (the next match may bring it
  // back within the epoch, so the first epoch's error need not show it).
  {
    Eigen::Vector2d truth;
    double yaw = 0;
    w.truth(before.t_s, &truth, &yaw);
    EXPECT_GT((after.p_n_m.template head<2>().template cast<double>() - truth).norm(), 3.0);
  }
  EXPECT_LT(rms(o.err, o.err.size() / 2), 1.0);  // and found its way back
}

// After the warm-up (the first matching attempts), pushing samples, matching included, makes no
// heap allocation at all (the process's operator new is counted).
TYPED_TEST(Locator, PerSamplePathAllocatesNothing) {
  using T = TypeParam;
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  auto loc = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), map.view(), start_of<T>(w));
  typename Loc<T>::Epoch e;
  typename Loc<T>::Event ev;
  std::size_t i = 0;
  auto push_and_drain = [&](const Sample& s) {
    push(*loc, s);
    while (loc->pop_epoch(&e)) {}
    while (loc->pop_event(&ev)) {}
  };
  for (; i < samples.size() && loc->counters().attempts < 3; ++i) push_and_drain(samples[i]);
  ASSERT_EQ(loc->counters().attempts, 3);
  const long attempts_before = loc->counters().attempts;
  g_allocations = 0;
  g_count_allocations = true;
  for (; i < samples.size(); ++i) push_and_drain(samples[i]);
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_GT(loc->counters().attempts - attempts_before, 20);  // the matching did run meanwhile
  // The counter is live: an allocation while armed is seen.
  g_count_allocations = true;
  auto probe = std::make_unique<int>(1);
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 1);
}

/// An executor on `n` threads started per run (a test's; the library's ThreadPool keeps them).
class ThreadsExecutor final : public mfm::SearchExecutor {
 public:
  explicit ThreadsExecutor(int n) : n_(n) {}
  int workers() const override { return n_; }
  void run(int count, Task task, void* context) override {
    std::vector<std::thread> threads;
    for (int i = 1; i < count; ++i) threads.emplace_back([=] { task(context, i); });
    if (count > 0) task(context, 0);
    for (auto& t : threads) t.join();
    ++runs_;
  }
  int runs() const { return runs_; }

 private:
  int n_;
  int runs_ = 0;
};

// The output does not depend on the executor: one worker and four threads give the same bits.
TYPED_TEST(Locator, OutputDoesNotDependOnTheNumberOfSearchThreads) {
  using T = TypeParam;
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  mfm::SerialExecutor serial;
  ThreadsExecutor four(4);
  auto a = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), map.view(), start_of<T>(w), &serial);
  auto b = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), map.view(), start_of<T>(w), &four);
  const RunOutput ra = run(*a, w, samples);
  const RunOutput rb = run(*b, w, samples);
  EXPECT_GE(four.runs(), 5);  // the wider searches did go to four threads (6 of them)
  ASSERT_EQ(ra.p.size(), rb.p.size());
  for (std::size_t i = 0; i < ra.p.size(); ++i) ASSERT_EQ(ra.p[i], rb.p[i]) << "epoch " << i;
  EXPECT_EQ(ra.counters.fixes, rb.counters.fixes);
  EXPECT_EQ(ra.counters.candidates, rb.counters.candidates);
}

}  // namespace

namespace {

// A copy made mid-walk (as a bank copies its hypotheses) continues exactly as the original: the
// search workspaces, which a copy does not carry (LazyWorkspaces), are scratch only.
TYPED_TEST(Locator, ACopyMidWalkContinuesAsTheOriginal) {
  using T = TypeParam;
  const SimWalk w;
  const auto samples = w.samples();
  const TestMap<T> map;
  const auto first = std::vector<Sample>(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2));
  const auto rest = std::vector<Sample>(samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2), samples.end());
  auto a = std::make_unique<Loc<T>>(params<T>(mfm::LocateMode::kAmfmPdr), map.view(), start_of<T>(w));
  const RunOutput before = run(*a, w, first);
  ASSERT_GE(before.counters.fixes, 3);  // it has searched: its workspaces hold a search's data
  auto b = std::make_unique<Loc<T>>(*a);
  const RunOutput ra = run(*a, w, rest);
  const RunOutput rb = run(*b, w, rest);
  ASSERT_GT(ra.counters.fixes, before.counters.fixes);  // and both search again after the copy
  ASSERT_EQ(ra.p.size(), rb.p.size());
  for (std::size_t i = 0; i < ra.p.size(); ++i) ASSERT_EQ(ra.p[i], rb.p[i]) << "epoch " << i;
  EXPECT_EQ(ra.counters.fixes, rb.counters.fixes);
  EXPECT_EQ(ra.counters.candidates, rb.counters.candidates);
}

// An IMU gap (no accelerometer or gyroscope samples; the magnetometer goes on) longer than the
// DTW band can absorb at the PDR's gap speed (1.5 m/s x 5 s = 7.5 m against 15 % of 13 m): no
// attempt until the profile holds none of its samples from before the gap, then matching again.
// A 1 s gap (1.5 m) keeps the profile: attempts go on within the next profile length. (Issue 4/6:
// the first attempt after a 5 s gap matched a profile spanning it and took a wrong fix.)
TYPED_TEST(Locator, ALongImuGapBreaksTheProfile) {
  using T = TypeParam;
  const SimWalk w;
  const TestMap<T> map;
  const mfm::LocatorParams<T> p = params<T>(mfm::LocateMode::kAmfmPdr);
  for (const double gap_s : {5.0, 1.0}) {
    const double t_gap = 50.0;
    std::vector<Sample> samples = w.samples();
    samples.erase(std::remove_if(samples.begin(), samples.end(),
                                 [&](const Sample& s) {
                                   return s.kind != Sample::kMag && s.t_s >= t_gap && s.t_s < t_gap + gap_s;
                                 }),
                  samples.end());
    auto loc = std::make_unique<Loc<T>>(p, map.view(), start_of<T>(w));
    typename Loc<T>::Event ev;
    typename Loc<T>::Epoch e;
    double walked_at_gap = -1;
    std::vector<double> walked_at_attempts_after;  // walked length at each attempt after the gap
    for (const Sample& s : samples) {
      push(*loc, s);
      while (loc->pop_epoch(&e)) {
        ASSERT_TRUE(e.p_n_m.allFinite());
        ASSERT_GT(e.sigma_m, T(0));
      }
      while (loc->pop_event(&ev))
        if (ev.t_s > t_gap) walked_at_attempts_after.push_back(double(loc->profile().walked_length_m()));
      if (walked_at_gap < 0 && loc->pdr().counters().gaps > 0)
        walked_at_gap = double(loc->profile().walked_length_m());
    }
    ASSERT_EQ(loc->pdr().counters().gaps, 1) << gap_s;
    ASSERT_GE(walked_at_gap, 0.0);
    ASSERT_FALSE(walked_at_attempts_after.empty()) << gap_s;  // matching resumes
    const double first_after = walked_at_attempts_after.front() - walked_at_gap;
    if (gap_s > 2) {
      EXPECT_GE(first_after, double(p.profile.length_m) - 0.5) << "an attempt on a profile spanning the gap";
    } else {
      EXPECT_LT(first_after, double(p.profile.length_m) - 3.0) << "a short gap kept the matching waiting";
    }
    EXPECT_GT(loc->counters().fixes, 10) << gap_s;
  }
}

struct Counted {
  static inline int alive = 0;
  int value;
  explicit Counted(int v = 7) : value(v) { ++alive; }
  Counted(const Counted& o) : value(o.value) { ++alive; }
  ~Counted() { --alive; }
};

TEST(LazyOptional, MakesResetsAndDestroysItsValue) {
  {
    mfm::LazyOptional<Counted> o;
    EXPECT_FALSE(o.has_value());
    EXPECT_EQ(Counted::alive, 0);  // nothing made by the default constructor
    o.emplace(3);
    ASSERT_TRUE(o);
    EXPECT_EQ(o->value, 3);
    EXPECT_EQ(Counted::alive, 1);
    o.emplace(5);  // the old value destroyed first
    EXPECT_EQ((*o).value, 5);
    EXPECT_EQ(Counted::alive, 1);
    o.reset();
    EXPECT_FALSE(o.has_value());
    EXPECT_EQ(Counted::alive, 0);
    o.emplace();
    EXPECT_EQ(o->value, 7);
  }
  EXPECT_EQ(Counted::alive, 0);  // the destructor destroyed the last one
}

TEST(LazyWorkspaces, MakesEachOnFirstUseValueInitialisedAndCopiesNone) {
  struct Ws {
    std::array<double, 4> v{};
  };
  mfm::LazyWorkspaces<Ws, 3> a;
  static_assert(mfm::LazyWorkspaces<Ws, 3>::size() == 3, "three slots");
  EXPECT_EQ(a[1].v[2], 0.0);  // made value-initialised, as a workspace made by value
  a[1].v[2] = 4.0;
  EXPECT_EQ(a[1].v[2], 4.0);  // the same one on the next use
  mfm::LazyWorkspaces<Ws, 3> b(a);
  EXPECT_EQ(b[1].v[2], 0.0);  // a copy makes its own
  b[1].v[2] = 9.0;
  b = a;
  EXPECT_EQ(b[1].v[2], 9.0);  // and assignment leaves it
  EXPECT_EQ(a[1].v[2], 4.0);
}

}  // namespace
