// TaskPool: every task of every run exactly once, on up to `threads` threads.

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "usard/daemon/task_pool.hpp"

namespace usard::daemon {
namespace {

TEST(TaskPool, RunsEveryTaskOnceInEveryRun) {
  for (const int threads : {1, 2, 4}) {
    TaskPool pool(threads);
    EXPECT_EQ(pool.concurrency(), threads);
    std::vector<std::atomic<int>> counts(16);
    for (int run = 0; run < 2000; ++run) {
      const int n = 1 + run % 16;
      for (auto& c : counts) c.store(0);
      pool.run(n, [&](int task) { counts[static_cast<std::size_t>(task)].fetch_add(1); });
      for (int t = 0; t < 16; ++t) {
        ASSERT_EQ(counts[static_cast<std::size_t>(t)].load(), t < n ? 1 : 0) << "run " << run << " task " << t;
      }
    }
  }
}

TEST(TaskPool, TasksRunInParallelOnTheWorkers) {
  TaskPool pool(2);
  std::mutex m;
  std::set<std::thread::id> seen;
  std::atomic<int> waiting{0};
  // Two tasks that each wait for the other: only finishes if they overlap.
  pool.run(2, [&](int) {
    {
      std::lock_guard lock(m);
      seen.insert(std::this_thread::get_id());
    }
    waiting.fetch_add(1);
    while (waiting.load() < 2) std::this_thread::yield();
  });
  EXPECT_EQ(seen.size(), 2U);
}

}  // namespace
}  // namespace usard::daemon
