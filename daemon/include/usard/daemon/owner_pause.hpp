#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>

#include "usard/hal/doorbell.hpp"

namespace usard::daemon {

/// Lets another thread read state that one thread alone owns (the fusion
/// thread's map, the loop-closure thread's pose graph) without copying it on
/// the owner's thread: the owner parks at a safe point, the top of its loop,
/// while the reader copies. The owner neither allocates nor does I/O while
/// parked; its input queues hold the samples that arrive meanwhile (their
/// overflow policies stand). Readers are served one at a time.
class OwnerPause {
 public:
  /// Reader: runs `read()` while the owner is parked, or at once when the
  /// owner is not running. `wake` is rung so that an idle owner comes round
  /// its loop. False, without calling `read`, when the owner reached no safe
  /// point within `timeout`.
  template <typename Read>
  bool whilePaused(Read&& read, std::chrono::milliseconds timeout, hal::Doorbell* wake) {
    std::lock_guard one_reader(reader_mutex_);
    std::unique_lock lock(mutex_);
    if (!running_) {
      read();
      return true;
    }
    requested_.store(true, std::memory_order_release);
    if (wake != nullptr) wake->ring();
    const bool reached = cv_.wait_for(lock, timeout, [this] { return parked_ || !running_; });
    if (reached) read();
    requested_.store(false, std::memory_order_release);
    cv_.notify_all();  // the owner goes on
    return reached;
  }

  /// Owner, at a safe point: parks while a reader reads. One atomic load
  /// when nobody asks.
  void safePoint() noexcept {
    if (!requested_.load(std::memory_order_acquire)) return;
    std::unique_lock lock(mutex_);
    if (!requested_.load(std::memory_order_relaxed)) return;
    parked_ = true;
    cv_.notify_all();
    cv_.wait(lock, [this] { return !requested_.load(std::memory_order_relaxed); });
    parked_ = false;
  }

  /// Owner: its thread starts or stops. Once stopped, readers read at once.
  void setRunning(bool running) noexcept {
    std::lock_guard lock(mutex_);
    running_ = running;
    cv_.notify_all();
  }

 private:
  std::mutex reader_mutex_;
  std::mutex mutex_;
  std::condition_variable cv_;
  // Written under mutex_; the owner's fast path reads it without the lock
  // (acquire, pairing with the reader's release) and re-checks under it.
  std::atomic<bool> requested_{false};
  bool parked_{false};
  bool running_{false};
};

}  // namespace usard::daemon
