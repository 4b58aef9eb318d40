// match/thread_pool.hpp: the persistent pool behind the candidate search runs every task exactly
// once per run, on its threads and the caller's, run after run.

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "mfm/match/thread_pool.hpp"

namespace {

struct Counts {
  std::vector<std::atomic<int>> hits;
  std::mutex mutex;
  std::set<std::thread::id> threads;
  explicit Counts(int n) : hits(static_cast<std::size_t>(n)) {}
};

void count_task(void* context, int i) {
  auto& c = *static_cast<Counts*>(context);
  ++c.hits[static_cast<std::size_t>(i)];
  std::this_thread::sleep_for(std::chrono::milliseconds(1));  // give the other threads a chance
  std::lock_guard<std::mutex> lock(c.mutex);
  c.threads.insert(std::this_thread::get_id());
}

TEST(ThreadPool, RunsEveryTaskOnceRunAfterRun) {
  mfm::match::ThreadPool pool(4);
  EXPECT_EQ(pool.workers(), 4);
  std::set<std::thread::id> seen;
  for (int run = 0; run < 50; ++run) {
    const int n = 1 + run % 9;
    Counts c(n);
    pool.run(n, &count_task, &c);
    for (int i = 0; i < n; ++i) ASSERT_EQ(c.hits[static_cast<std::size_t>(i)].load(), 1) << "run " << run << " task " << i;
    seen.insert(c.threads.begin(), c.threads.end());
  }
  EXPECT_GT(seen.size(), 1u);  // the pool's threads did take tasks
  EXPECT_LE(seen.size(), 4u);  // and no thread was started per run
  pool.run(0, &count_task, nullptr);  // nothing to do: returns at once
}

TEST(ThreadPool, OneWorkerIsTheCallingThread) {
  mfm::match::ThreadPool pool(1);
  EXPECT_EQ(pool.workers(), 1);
  Counts c(5);
  pool.run(5, &count_task, &c);
  ASSERT_EQ(c.threads.size(), 1u);
  EXPECT_EQ(*c.threads.begin(), std::this_thread::get_id());
  EXPECT_GE(mfm::match::ThreadPool(0).workers(), 1);  // 0: the machine's
}

}  // namespace
