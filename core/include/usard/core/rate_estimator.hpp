#pragma once

#include <cstddef>
#include <memory>

#include "usard/core/time.hpp"

namespace usard {

/// Measures an event rate over a sliding time window, from the event times
/// alone. Fixed storage: no allocation after construction.
///
/// Thread-compatible (one thread updates it).
class RateEstimator {
 public:
  /// `max_events` bounds the events kept; choose it above rate * window.
  RateEstimator(Duration window, std::size_t max_events);

  void addEvent(TimePoint t) noexcept;

  /// Events per second among the events within `window` before `now`;
  /// 0 with fewer than two such events.
  double rateHz(TimePoint now) const noexcept;

  Duration window() const noexcept { return window_; }

 private:
  Duration window_;
  std::size_t capacity_;
  std::unique_ptr<TimePoint[]> times_;
  std::size_t next_{0};
  std::size_t count_{0};
};

}  // namespace usard
