// A fixed pool of worker threads that runs one parallel loop at a time.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace armada {

/// Persistent workers for batched work: parallel_for splits [0, count) into one contiguous
/// range per thread and returns when all are done. The calling thread takes the first range,
/// so a pool of 1 thread runs everything inline with no synchronisation.
class ThreadPool {
 public:
  /// A pool of `threads` threads in all (the caller counts as one); 0 means the hardware
  /// concurrency.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  /// Calls body(begin, end) on disjoint ranges covering [0, count), in parallel. An exception
  /// thrown by a body is rethrown here (the first one) after every range has finished.
  void parallel_for(int count, const std::function<void(int, int)>& body);
  /// Total threads, the caller included.
  int size() const { return static_cast<int>(workers_.size()) + 1; }

 private:
  void work(int index);
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, finished_;
  const std::function<void(int, int)>* body_ = nullptr;
  int count_ = 0;
  int pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

}  // namespace armada
