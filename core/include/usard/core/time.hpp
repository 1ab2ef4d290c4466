#pragma once

#include <chrono>
#include <cstdint>

namespace usard {

/// The daemon's time base: nanoseconds on its monotonic clock. In simulated
/// mode this is simulated time, in real mode CLOCK_MONOTONIC. Every sample
/// time, deadline and age in the process is expressed in it.
struct DaemonClock {
  using rep = std::int64_t;
  using period = std::nano;
  using duration = std::chrono::nanoseconds;
  using time_point = std::chrono::time_point<DaemonClock, duration>;
  static constexpr bool is_steady = true;  // NOLINT(readability-identifier-naming): the chrono Clock interface
};

using TimePoint = DaemonClock::time_point;
using Duration = DaemonClock::duration;

constexpr TimePoint timeFromNanos(std::int64_t ns) {
  return TimePoint{Duration{ns}};
}
constexpr std::int64_t toNanos(TimePoint t) {
  return t.time_since_epoch().count();
}
constexpr double toSeconds(Duration d) {
  return std::chrono::duration<double>(d).count();
}
constexpr double toSeconds(TimePoint t) {
  return toSeconds(t.time_since_epoch());
}
constexpr Duration durationFromSeconds(double s) {
  return std::chrono::duration_cast<Duration>(std::chrono::duration<double>(s));
}

}  // namespace usard
