#include "armada/env/thread_pool.hpp"

#include <algorithm>

namespace armada {

namespace {
std::pair<int, int> range_of(int index, int parts, int count) {
  const int begin = static_cast<int>(static_cast<long long>(count) * index / parts);
  const int end = static_cast<int>(static_cast<long long>(count) * (index + 1) / parts);
  return {begin, end};
}
}  // namespace

ThreadPool::ThreadPool(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work(t); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::work(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(int, int)>* body;
    int count;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      body = body_;
      count = count_;
    }
    const auto [begin, end] = range_of(index, size(), count);
    std::exception_ptr error;
    if (begin < end) {
      try {
        (*body)(begin, end);
      } catch (...) {
        error = std::current_exception();
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (error && !error_) error_ = error;
    if (--pending_ == 0) finished_.notify_one();
  }
}

void ThreadPool::parallel_for(int count, const std::function<void(int, int)>& body) {
  if (count <= 0) return;
  if (workers_.empty() || count == 1) {
    body(0, count);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    body_ = &body;
    count_ = count;
    pending_ = static_cast<int>(workers_.size());
    error_ = nullptr;
    ++generation_;
  }
  start_.notify_all();
  std::exception_ptr error;
  const auto [begin, end] = range_of(0, size(), count);
  try {
    body(begin, end);
  } catch (...) {
    error = std::current_exception();
  }
  std::unique_lock<std::mutex> lock(mutex_);
  finished_.wait(lock, [&] { return pending_ == 0; });
  if (!error) error = error_;
  body_ = nullptr;
  if (error) std::rethrow_exception(error);
}

}  // namespace armada
