#include "usard/core/rate_estimator.hpp"

namespace usard {

RateEstimator::RateEstimator(Duration window, std::size_t max_events)
    : window_(window), capacity_(max_events < 2 ? 2 : max_events), times_(std::make_unique<TimePoint[]>(capacity_)) {}

void RateEstimator::addEvent(TimePoint t) noexcept {
  times_[next_] = t;
  next_ = (next_ + 1) % capacity_;
  if (count_ < capacity_) ++count_;
}

double RateEstimator::rateHz(TimePoint now) const noexcept {
  if (count_ < 2) return 0.0;
  const std::size_t newest = (next_ + capacity_ - 1) % capacity_;
  const TimePoint newest_time = times_[newest];
  if (now - newest_time > window_) return 0.0;  // stream went silent
  // Walk back from the newest event while events are inside the window.
  std::size_t used = 1;
  TimePoint oldest_time = newest_time;
  while (used < count_) {
    const std::size_t idx = (newest + capacity_ - used) % capacity_;
    if (now - times_[idx] > window_) break;
    oldest_time = times_[idx];
    ++used;
  }
  if (used < 2 || newest_time <= oldest_time) return 0.0;
  return static_cast<double>(used - 1) / toSeconds(newest_time - oldest_time);
}

}  // namespace usard
