#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "usard/core/detection/task_runner.hpp"

namespace usard::daemon {

/// A fixed set of worker threads for detection::TaskRunner: the caller runs
/// task 0 itself and threads-1 workers take the others. Started once; run()
/// allocates nothing. Not for the real-time threads (it blocks until done).
class TaskPool final : public detection::TaskRunner {
 public:
  explicit TaskPool(int threads);
  ~TaskPool() override;

  [[nodiscard]] int concurrency() const noexcept override { return static_cast<int>(workers_.size()) + 1; }
  void run(int count, const std::function<void(int task)>& task) override;

 private:
  void work(std::size_t index);

  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* task_{nullptr};
  int count_{0};
  int next_{0};
  int running_{0};
  std::uint64_t generation_{0};
  bool stopping_{false};
  std::vector<std::thread> workers_;
};

}  // namespace usard::daemon
