#include "armada/env/thread_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <vector>

using namespace armada;

TEST(ThreadPool, CoversEveryIndexExactlyOnce) {
  for (int threads : {1, 2, 3}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (int count : {0, 1, 2, 5, 64, 1001}) {
      std::vector<std::atomic<int>> hits(count);
      for (int repeat = 0; repeat < 3; ++repeat) {
        pool.parallel_for(count, [&](int begin, int end) {
          for (int i = begin; i < end; ++i) hits[i]++;
        });
      }
      for (int i = 0; i < count; ++i) ASSERT_EQ(hits[i].load(), 3) << "threads " << threads << " count " << count;
    }
  }
}

TEST(ThreadPool, RethrowsAnExceptionFromAnyRange) {
  ThreadPool pool(2);
  EXPECT_THROW(pool.parallel_for(10, [](int begin, int) {
    if (begin > 0) throw std::runtime_error("worker");
  }), std::runtime_error);
  // The pool still works afterwards.
  std::atomic<int> sum{0};
  pool.parallel_for(10, [&](int begin, int end) { sum += end - begin; });
  EXPECT_EQ(sum.load(), 10);
}
