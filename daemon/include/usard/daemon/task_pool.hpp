#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "usard/core/detection/task_runner.hpp"

namespace usard::daemon {

/// Raises the calling thread's niceness by `nice` (capped at 19); false if
/// the system refuses (errno says why; the unit's SystemCallFilter allows
/// setpriority for this).
bool lowerThisThreadsPriority(int nice) noexcept;

/// Names the calling thread for ps -L, top -H, perf and gdb (at most 15
/// characters; longer names are cut).
void nameThisThread(const char* name) noexcept;

/// A fixed set of worker threads for detection::TaskRunner: the caller runs
/// task 0 itself and threads-1 workers take the others. Started once; run()
/// allocates nothing. Not for the real-time threads (it blocks until done).
class TaskPool final : public detection::TaskRunner {
 public:
  /// `nice`: added to each worker's scheduling niceness (Linux threads have
  /// their own), so that best-effort work yields to the rest.
  /// `name`: the workers are called NAME-1, NAME-2, ...
  explicit TaskPool(int threads, int nice = 0, const char* name = "usard-pool");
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
