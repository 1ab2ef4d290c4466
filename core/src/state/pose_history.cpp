#include "usard/core/state/pose_history.hpp"

#include <cmath>

namespace usard::state {

void PoseHistory::add(double time_s, const PoseWithCovariance2D& pose) noexcept {
  if (!std::isfinite(time_s)) return;
  if (size_ > 0) {
    const double newest = newestTime();
    if (time_s < newest) {
      ++out_of_order_;
      return;
    }
    if (time_s == newest) {
      ring_[(first_ + size_ - 1) % kCapacity].pose = pose;
      return;
    }
  }
  if (size_ == kCapacity) {
    ring_[first_] = {time_s, pose};
    first_ = (first_ + 1) % kCapacity;
    return;
  }
  ring_[(first_ + size_) % kCapacity] = {time_s, pose};
  ++size_;
}

std::optional<PoseWithCovariance2D> PoseHistory::at(double time_s, double max_extrapolation_s) const noexcept {
  if (size_ == 0 || !std::isfinite(time_s) || time_s < oldestTime()) return std::nullopt;
  if (time_s > newestTime()) {
    if (time_s - newestTime() > max_extrapolation_s) return std::nullopt;
    return entry(size_ - 1).pose;
  }
  // The first pose at or after time_s.
  std::size_t lo = 0;
  std::size_t hi = size_ - 1;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (entry(mid).time_s < time_s) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  const Entry& after = entry(lo);
  if (after.time_s == time_s || lo == 0) return after.pose;
  const Entry& before = entry(lo - 1);
  const double f = (time_s - before.time_s) / (after.time_s - before.time_s);
  PoseWithCovariance2D out;
  out.pose.x = before.pose.pose.x + f * (after.pose.pose.x - before.pose.pose.x);
  out.pose.y = before.pose.pose.y + f * (after.pose.pose.y - before.pose.pose.y);
  out.pose.yaw = normalizeAngle(before.pose.pose.yaw + f * normalizeAngle(after.pose.pose.yaw - before.pose.pose.yaw));
  out.covariance = (1.0 - f) * before.pose.covariance + f * after.pose.covariance;
  return out;
}

void PoseHistory::clear() noexcept {
  first_ = 0;
  size_ = 0;
}

}  // namespace usard::state
