#pragma once

#include <Eigen/Core>

#include <atomic>
#include <cstddef>
#include <memory>

#include "usard/core/pose.hpp"
#include "usard/core/time.hpp"

namespace usard::daemon {

struct TrajectoryPoint {
  TimePoint time{};
  Pose2D pose;
  /// Of (x, y, yaw), from the robot-state EKF; zero without one.
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
};

/// Append-only log of robot poses, written by the fusion thread and read by
/// whoever saves the outputs. Storage is sized once; an entry is immutable
/// once the count covers it, so readers need no lock.
class TrajectoryLog {
 public:
  explicit TrajectoryLog(std::size_t capacity)
      : capacity_(capacity), points_(std::make_unique<TrajectoryPoint[]>(capacity)) {}

  /// Writer only. False (and counted) once full.
  bool append(const TrajectoryPoint& p) noexcept {
    const std::size_t n = count_.load(std::memory_order_relaxed);  // own index
    if (n >= capacity_) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    points_[n] = p;
    // release: the entry is complete before a reader can count it.
    count_.store(n + 1, std::memory_order_release);
    return true;
  }

  /// Readers: entries [0, size()) are stable.
  std::size_t size() const noexcept { return count_.load(std::memory_order_acquire); }  // acquire: pairs with append
  const TrajectoryPoint& operator[](std::size_t i) const noexcept { return points_[i]; }
  std::size_t capacity() const noexcept { return capacity_; }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  std::size_t capacity_;
  std::unique_ptr<TrajectoryPoint[]> points_;
  std::atomic<std::size_t> count_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

}  // namespace usard::daemon
