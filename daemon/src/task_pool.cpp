#include "usard/daemon/task_pool.hpp"

#include <pthread.h>
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <string>
#include <system_error>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace usard::daemon {

TaskPool::TaskPool(int threads, int nice, const char* name) {
  const int extra = std::max(0, threads - 1);
  workers_.reserve(static_cast<std::size_t>(extra));
  for (int i = 0; i < extra; ++i) {
    workers_.emplace_back([this, i, nice, base = std::string(name)] {
      nameThisThread(fmt::format("{}-{}", base, i + 1).c_str());
      if (nice != 0 && !lowerThisThreadsPriority(nice)) {
        spdlog::warn("{}-{}: cannot lower the thread's priority by {}: {}", base, i + 1, nice,
                     std::error_code(errno, std::generic_category()).message());
      }
      work(static_cast<std::size_t>(i));
    });
  }
}

void nameThisThread(const char* name) noexcept {
  std::array<char, 16> cut{};  // the kernel's limit, with the terminating zero
  std::strncpy(cut.data(), name, cut.size() - 1);
  (void)pthread_setname_np(pthread_self(), cut.data());
}

bool lowerThisThreadsPriority(int nice) noexcept {
  // PRIO_PROCESS with thread id 0 is the calling thread on Linux.
  errno = 0;
  const int current = getpriority(PRIO_PROCESS, 0);
  if (current == -1 && errno != 0) return false;
  return setpriority(PRIO_PROCESS, 0, std::min(19, current + nice)) == 0;
}

TaskPool::~TaskPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
}

void TaskPool::run(int count, const std::function<void(int task)>& task) {
  if (count <= 0) return;
  if (workers_.empty() || count == 1) {
    for (int i = 0; i < count; ++i) task(i);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    task_ = &task;
    count_ = count;
    next_ = 0;
    running_ = 0;
    ++generation_;
  }
  wake_.notify_all();
  // The caller takes tasks too, until none is left.
  for (;;) {
    int mine = 0;
    {
      std::lock_guard lock(mutex_);
      if (next_ >= count_) break;
      mine = next_++;
      ++running_;
    }
    task(mine);
    std::lock_guard lock(mutex_);
    --running_;
  }
  std::unique_lock lock(mutex_);
  done_.wait(lock, [this] { return running_ == 0 && next_ >= count_; });
  task_ = nullptr;
}

void TaskPool::work(std::size_t /*index*/) {
  std::uint64_t seen = 0;
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return stopping_ || (generation_ != seen && task_ != nullptr && next_ < count_); });
    if (stopping_) return;
    seen = generation_;
    while (task_ != nullptr && next_ < count_) {
      const int mine = next_++;
      ++running_;
      const auto* task = task_;
      lock.unlock();
      (*task)(mine);
      lock.lock();
      --running_;
    }
    done_.notify_all();
  }
}

}  // namespace usard::daemon
