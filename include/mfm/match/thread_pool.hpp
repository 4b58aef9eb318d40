#pragma once
/// @file match/thread_pool.hpp
/// A persistent pool of threads that runs the core's candidate search (search_executor.hpp): the
/// threads are made once and wait between updates, so an update costs no thread start.

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "mfm/search_executor.hpp"

namespace mfm::match {

class ThreadPool final : public SearchExecutor {
 public:
  /// `workers` threads in all, the calling thread included (it runs task 0); 0: the machine's
  /// hardware concurrency.
  explicit ThreadPool(int workers = 0);
  ~ThreadPool() override;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int workers() const override { return static_cast<int>(threads_.size()) + 1; }
  /// Runs the tasks on the pool and the calling thread; returns when all are done. Not reentrant:
  /// one run() at a time.
  void run(int count, Task task, void* context) override;

 private:
  void loop(int id);

  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  Task task_ = nullptr;
  void* context_ = nullptr;
  int count_ = 0;       ///< tasks of the current run
  int next_ = 0;        ///< next task to hand out
  int pending_ = 0;     ///< tasks of the current run not finished
  long generation_ = 0; ///< runs started (wakes the workers)
  bool stop_ = false;
};

}  // namespace mfm::match
