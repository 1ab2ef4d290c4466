#pragma once

#include <functional>

namespace usard::detection {

/// Runs independent tasks 0..count-1, possibly in parallel, and returns
/// when all are done. core/ has no threads: the daemon and the tools pass a
/// pool; without one, tasks run in order on the caller's thread.
class TaskRunner {
 public:
  virtual ~TaskRunner() = default;
  TaskRunner() = default;
  TaskRunner(const TaskRunner&) = delete;
  TaskRunner& operator=(const TaskRunner&) = delete;

  /// Threads the tasks may run on (1: the caller's only).
  [[nodiscard]] virtual int concurrency() const noexcept = 0;
  virtual void run(int count, const std::function<void(int task)>& task) = 0;
};

/// Every task on the caller's thread, in order.
class SerialTaskRunner final : public TaskRunner {
 public:
  [[nodiscard]] int concurrency() const noexcept override { return 1; }
  void run(int count, const std::function<void(int task)>& task) override {
    for (int i = 0; i < count; ++i) task(i);
  }
};

}  // namespace usard::detection
