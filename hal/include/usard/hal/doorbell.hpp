#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>

namespace usard::hal {

/// Wakes a consumer thread when any of its producers has news. Producers
/// ring(); the consumer reads ticket(), checks its inputs, and waits with
/// that ticket, so a ring between the check and the wait is never lost.
/// Linux futex underneath; no allocation, no locks.
class Doorbell {
 public:
  void ring() noexcept;
  std::uint32_t ticket() const noexcept { return counter_.load(std::memory_order_acquire); }
  /// Returns when the counter differs from `ticket`, or after `timeout`.
  void waitFor(std::uint32_t ticket, std::chrono::nanoseconds timeout) noexcept;

 private:
  std::atomic<std::uint32_t> counter_{0};
  std::atomic<std::uint32_t> waiters_{0};
};

}  // namespace usard::hal
