#include "usard/hal/doorbell.hpp"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <ctime>

namespace usard::hal {
namespace {
static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t), "futex needs a plain 32-bit word");

std::uint32_t* futexWord(std::atomic<std::uint32_t>& a) {
  // std::atomic<uint32_t> has the size and layout of uint32_t (asserted above);
  // the kernel only ever reads this word atomically.
  return reinterpret_cast<std::uint32_t*>(&a);  // NOLINT(cppcoreguidelines-pro-type-reinterpret-cast)
}
}  // namespace

void Doorbell::ring() noexcept {
  // release: what the producer published before ringing is visible to a
  // consumer that sees the new counter (it loads with acquire).
  counter_.fetch_add(1, std::memory_order_release);
  // seq_cst pairs with the seq_cst increment in waitFor(): either we see the
  // waiter and wake it, or it sees our new counter and does not sleep.
  if (waiters_.load(std::memory_order_seq_cst) != 0) {
    syscall(SYS_futex, futexWord(counter_), FUTEX_WAKE_PRIVATE, 1, nullptr, nullptr, 0);
  }
}

void Doorbell::waitFor(std::uint32_t ticket, std::chrono::nanoseconds timeout) noexcept {
  waiters_.fetch_add(1, std::memory_order_seq_cst);
  if (counter_.load(std::memory_order_seq_cst) == ticket) {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(timeout.count() / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(timeout.count() % 1'000'000'000);
    // The kernel re-checks the word against `ticket` before sleeping.
    syscall(SYS_futex, futexWord(counter_), FUTEX_WAIT_PRIVATE, ticket, &ts, nullptr, 0);
  }
  waiters_.fetch_sub(1, std::memory_order_relaxed);
}

}  // namespace usard::hal
