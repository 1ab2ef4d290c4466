#include "usard/hal/clock.hpp"

#include <algorithm>
#include <thread>

namespace usard::hal {
namespace {
// Sleeps are cut into slices so a stop request is seen within this time.
constexpr auto kStopSlice = std::chrono::milliseconds(20);

bool sleepUntilSteady(std::chrono::steady_clock::time_point deadline, const std::stop_token& stop) {
  while (!stop.stop_requested()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return true;
    std::this_thread::sleep_until(std::min(deadline, now + kStopSlice));
  }
  return false;
}
}  // namespace

TimePoint MonotonicClock::now() const noexcept {
  return TimePoint{std::chrono::duration_cast<Duration>(std::chrono::steady_clock::now().time_since_epoch())};
}

bool MonotonicClock::sleepUntil(TimePoint deadline, const std::stop_token& stop) const noexcept {
  return sleepUntilSteady(std::chrono::steady_clock::time_point{deadline.time_since_epoch()}, stop);
}

SimClock::SimClock(double speed) : speed_(speed < 0.0 ? 0.0 : speed), wall_start_(std::chrono::steady_clock::now()) {}

TimePoint SimClock::now() const noexcept {
  if (speed_ == 0.0) return timeFromNanos(progress_ns_.load(std::memory_order_acquire));
  const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - wall_start_;
  return TimePoint{durationFromSeconds(wall.count() * speed_)};
}

bool SimClock::sleepUntil(TimePoint deadline, const std::stop_token& stop) const noexcept {
  if (stop.stop_requested()) return false;
  if (speed_ == 0.0) return true;
  const auto wall_offset = std::chrono::duration<double>(toSeconds(deadline) / speed_);
  return sleepUntilSteady(wall_start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(wall_offset),
                          stop);
}

void SimClock::advanceTo(TimePoint t) noexcept {
  const std::int64_t ns = toNanos(t);
  std::int64_t current = progress_ns_.load(std::memory_order_relaxed);
  // release: readers of now() see progress only after what led to it.
  while (ns > current &&
         !progress_ns_.compare_exchange_weak(current, ns, std::memory_order_release, std::memory_order_relaxed)) {
  }
}

}  // namespace usard::hal
