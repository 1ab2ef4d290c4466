#include "usard/core/device_clock.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace usard {

CounterUnwrapper::CounterUnwrapper(int bits) noexcept
    : bits_(std::clamp(bits, 2, 63)), mask_((std::uint64_t{1} << bits_) - 1) {}

std::int64_t CounterUnwrapper::unwrap(std::uint64_t raw) noexcept {
  raw &= mask_;
  if (!started_) {
    started_ = true;
    last_raw_ = raw;
    last_ = static_cast<std::int64_t>(raw);
    return last_;
  }
  // The step modulo 2^bits, read as signed: the shorter way round.
  const std::uint64_t forward = (raw - last_raw_) & mask_;
  const std::uint64_t half = std::uint64_t{1} << (bits_ - 1);
  const std::int64_t step = forward < half ? static_cast<std::int64_t>(forward)
                                           : static_cast<std::int64_t>(forward) - static_cast<std::int64_t>(mask_ + 1);
  if (step > 0 && raw < last_raw_) ++wraps_;
  last_raw_ = raw;
  last_ += step;
  return last_;
}

DeviceClockMapper::DeviceClockMapper(DeviceClockOptions options)
    : options_(options),
      ring_(std::make_unique<Pair[]>(std::max<std::size_t>(options.capacity, 2))),
      hull_(std::make_unique<Pair[]>(std::max<std::size_t>(options.capacity, 2))) {
  options_.capacity = std::max<std::size_t>(options_.capacity, 2);
}

void DeviceClockMapper::reset() noexcept {
  count_ = 0;
  first_ = 0;
  slope_ = 0;
  intercept_ = 0;
  drift_estimated_ = false;
  mean_excess_s_ = 0;
}

void DeviceClockMapper::restartWith(std::int64_t device_ns, TimePoint host_arrival) noexcept {
  // The drift of the crystal survives a reset of its counter; the offset
  // does not.
  const double slope = slope_;
  reset();
  slope_ = slope;
  device_ref_ns_ = device_ns;
  offset_ref_ns_ = toNanos(host_arrival) - device_ns;
  newest_device_ns_ = device_ns;
  ring_[0] = {0.0, 0.0};
  count_ = 1;
  refit();
}

DeviceClockMapper::Update DeviceClockMapper::add(std::int64_t device_ns, TimePoint host_arrival) noexcept {
  if (count_ == 0) {
    restartWith(device_ns, host_arrival);
    return Update::kAccepted;
  }
  const std::int64_t jump_ns = options_.jump_threshold.count();
  if (device_ns < newest_device_ns_ - jump_ns) {
    ++jumps_;
    restartWith(device_ns, host_arrival);
    return Update::kJumped;
  }
  if (device_ns < newest_device_ns_) {
    ++out_of_order_;
    return Update::kOutOfOrder;
  }
  const double x = static_cast<double>(device_ns - device_ref_ns_) * 1e-9;
  const double y = static_cast<double>(toNanos(host_arrival) - device_ns - offset_ref_ns_) * 1e-9;
  // Under the minimum-delay model nothing arrives before the envelope; a
  // pair far below it means the device's counter leapt forward.
  if (y < intercept_ + slope_ * x - static_cast<double>(jump_ns) * 1e-9) {
    ++jumps_;
    restartWith(device_ns, host_arrival);
    return Update::kJumped;
  }
  if (device_ns == newest_device_ns_) {
    Pair& newest = ring_[(first_ + count_ - 1) % options_.capacity];
    if (y < newest.y) {
      newest.y = y;
      refit();
    }
    return Update::kAccepted;
  }
  const double window_s = toSeconds(options_.window);
  while (count_ > 0 && (count_ == options_.capacity || x - at(0).x > window_s)) {
    first_ = (first_ + 1) % options_.capacity;
    --count_;
  }
  ring_[(first_ + count_) % options_.capacity] = {x, y};
  ++count_;
  newest_device_ns_ = device_ns;
  refit();
  return Update::kAccepted;
}

void DeviceClockMapper::refit() noexcept {
  // Lower convex hull by the monotone chain; x is strictly increasing.
  std::size_t hull_size = 0;
  double sum_x = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const Pair& p = at(i);
    sum_x += p.x;
    while (hull_size >= 2) {
      const Pair& a = hull_[hull_size - 2];
      const Pair& b = hull_[hull_size - 1];
      // Drop b when it lies on or above the segment a-p.
      const double cross = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
      if (cross > 0) break;
      --hull_size;
    }
    hull_[hull_size++] = p;
  }
  const double mean_x = sum_x / static_cast<double>(count_);
  const double span = at(count_ - 1).x - at(0).x;
  const double max_slope = options_.max_drift_ppm * 1e-6;

  bool from_edge = false;
  if (hull_size >= 2 && span >= toSeconds(options_.min_span_for_drift)) {
    for (std::size_t k = 0; k + 1 < hull_size; ++k) {
      if (hull_[k + 1].x >= mean_x || k + 2 == hull_size) {
        const double slope = (hull_[k + 1].y - hull_[k].y) / (hull_[k + 1].x - hull_[k].x);
        if (std::abs(slope) <= max_slope) {
          slope_ = slope;
          intercept_ = hull_[k].y - slope * hull_[k].x;
          from_edge = true;
        } else {
          slope_ = std::clamp(slope, -max_slope, max_slope);
        }
        break;
      }
    }
  }
  drift_estimated_ = drift_estimated_ || from_edge;
  if (!from_edge) {
    // Offset only: the lowest pair under the current drift.
    double lowest = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < count_; ++i) lowest = std::min(lowest, at(i).y - slope_ * at(i).x);
    intercept_ = lowest;
  }
  double excess = 0;
  for (std::size_t i = 0; i < count_; ++i) excess += at(i).y - (intercept_ + slope_ * at(i).x);
  mean_excess_s_ = excess / static_cast<double>(count_);
}

std::optional<TimePoint> DeviceClockMapper::toHost(std::int64_t device_ns) const noexcept {
  if (count_ == 0) return std::nullopt;
  const double x = static_cast<double>(device_ns - device_ref_ns_) * 1e-9;
  const auto envelope_ns = static_cast<std::int64_t>(std::llround((intercept_ + slope_ * x) * 1e9));
  return timeFromNanos(device_ns + offset_ref_ns_ + envelope_ns + options_.device_resolution.count() / 2);
}

std::int64_t DeviceClockMapper::offsetNs() const noexcept {
  if (count_ == 0) return 0;
  const double x = static_cast<double>(newest_device_ns_ - device_ref_ns_) * 1e-9;
  return offset_ref_ns_ + static_cast<std::int64_t>(std::llround((intercept_ + slope_ * x) * 1e9));
}

std::optional<RoundTripOffset> estimateOffset(const ClockRoundTrip* trips, std::size_t count, Duration resolution) {
  if (count == 0) return std::nullopt;
  std::int64_t low = std::numeric_limits<std::int64_t>::min();
  std::int64_t high = std::numeric_limits<std::int64_t>::max();
  std::size_t fastest = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const ClockRoundTrip& t = trips[i];
    low = std::max(low, toNanos(t.sent) - t.device_ns - resolution.count());
    high = std::min(high, toNanos(t.received) - t.device_ns);
    if (t.received - t.sent < trips[fastest].received - trips[fastest].sent) fastest = i;
  }
  if (low <= high) return RoundTripOffset{low + (high - low) / 2, (high - low) / 2, true};
  const ClockRoundTrip& t = trips[fastest];
  const std::int64_t mid = toNanos(t.sent) + (t.received - t.sent).count() / 2;
  return RoundTripOffset{mid - t.device_ns - resolution.count() / 2,
                         (t.received - t.sent).count() / 2 + resolution.count() / 2, false};
}

}  // namespace usard
