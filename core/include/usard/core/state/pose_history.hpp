#pragma once

#include <array>
#include <cstddef>
#include <optional>

#include "usard/core/pose.hpp"

namespace usard::state {

/// The robot's recent poses with their covariance, oldest first, so that a
/// measurement stamped earlier (a camera frame the detector has only just
/// finished) is placed from the pose the robot had at that time, not from
/// the newest one. Fixed capacity and no allocation: when it is full the
/// oldest pose goes.
class PoseHistory {
 public:
  /// At the fusion thread's rate (about 200 poses a second) this keeps the
  /// last 10 s or more.
  static constexpr std::size_t kCapacity = 2048;

  struct Entry {
    double time_s{0.0};
    PoseWithCovariance2D pose;
  };

  /// Adds the pose at `time_s`. A time before the newest is ignored (and
  /// counted); an equal time replaces the newest pose.
  void add(double time_s, const PoseWithCovariance2D& pose) noexcept;

  /// The pose at `time_s`, interpolated between the two poses around it:
  /// position and covariance linearly, yaw along the shorter arc. Up to
  /// `max_extrapolation_s` after the newest pose, the newest pose. Nullopt
  /// before the oldest pose or later than that.
  [[nodiscard]] std::optional<PoseWithCovariance2D> at(double time_s, double max_extrapolation_s = 0.0) const noexcept;

  /// Forgets every pose (the filter restarted, or loop closure moved the
  /// frame they are in).
  void clear() noexcept;

  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  /// Only when not empty.
  [[nodiscard]] double oldestTime() const noexcept { return entry(0).time_s; }
  [[nodiscard]] double newestTime() const noexcept { return entry(size_ - 1).time_s; }
  [[nodiscard]] std::size_t outOfOrder() const noexcept { return out_of_order_; }

 private:
  /// The i-th pose from the oldest.
  const Entry& entry(std::size_t i) const noexcept { return ring_[(first_ + i) % kCapacity]; }

  std::array<Entry, kCapacity> ring_{};
  std::size_t first_{0};
  std::size_t size_{0};
  std::size_t out_of_order_{0};
};

}  // namespace usard::state
