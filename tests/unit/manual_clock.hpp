// A daemon clock that a test sets by hand.
#pragma once

#include "usard/hal/clock.hpp"

namespace usard::testing {

class ManualClock final : public hal::Clock {
 public:
  TimePoint now() const noexcept override { return now_; }
  bool sleepUntil(TimePoint, const std::stop_token& stop) const noexcept override { return !stop.stop_requested(); }
  bool isSimulated() const noexcept override { return true; }
  void set(TimePoint t) { now_ = t; }

 private:
  TimePoint now_{};
};

}  // namespace usard::testing
