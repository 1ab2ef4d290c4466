#pragma once

#include <atomic>
#include <chrono>
#include <stop_token>

#include "usard/core/time.hpp"

namespace usard::hal {

/// The time source every component gets injected. Nothing in usard reads a
/// system clock directly.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimePoint now() const noexcept = 0;
  /// Blocks until `deadline` or until `stop` is requested; false when stopped.
  virtual bool sleepUntil(TimePoint deadline, const std::stop_token& stop) const noexcept = 0;
  virtual bool isSimulated() const noexcept = 0;
  /// True when simulated time runs as fast as possible: producers then pace
  /// themselves on their consumers instead of dropping, which keeps the run
  /// deterministic.
  virtual bool isFreeRunning() const noexcept { return false; }
  /// The consumer's progress in a free-running simulation; ignored otherwise.
  virtual void advanceTo(TimePoint) noexcept {}
};

/// CLOCK_MONOTONIC, for real devices.
class MonotonicClock final : public Clock {
 public:
  TimePoint now() const noexcept override;
  bool sleepUntil(TimePoint deadline, const std::stop_token& stop) const noexcept override;
  bool isSimulated() const noexcept override { return false; }
};

/// Simulated time starting at 0. With speed > 0 it runs at `speed` times real
/// time; with speed 0 it runs free, and now() is the consumer's progress.
class SimClock final : public Clock {
 public:
  explicit SimClock(double speed);
  TimePoint now() const noexcept override;
  bool sleepUntil(TimePoint deadline, const std::stop_token& stop) const noexcept override;
  bool isSimulated() const noexcept override { return true; }
  bool isFreeRunning() const noexcept override { return speed_ == 0.0; }
  void advanceTo(TimePoint t) noexcept override;
  double speed() const noexcept { return speed_; }

 private:
  double speed_;
  std::chrono::steady_clock::time_point wall_start_;
  std::atomic<std::int64_t> progress_ns_{0};
};

}  // namespace usard::hal
