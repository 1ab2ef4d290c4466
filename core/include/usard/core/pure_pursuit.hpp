#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "usard/core/pose.hpp"
#include "usard/core/time.hpp"

namespace usard {

/// Limits and gains of a differential-drive base following a path.
struct PathFollowingParameters {
  double lookahead_m{0.6};
  double max_speed_m_s{0.5};
  double max_yaw_rate_rad_s{1.0};
  double max_acceleration_m_s2{0.5};
  /// Laps of a closed path before the robot stops; ignored for open paths.
  int laps{1};
};

/// The robot's motion at one instant.
struct MotionSample {
  TimePoint time{};
  Pose2D pose;
  double speed_m_s{0};
  double yaw_rate_rad_s{0};
};

/// A polyline path, closed (a loop) or open, with arc-length lookup.
class WaypointPath {
 public:
  WaypointPath(std::vector<Eigen::Vector2d> waypoints, bool closed);

  double length() const noexcept { return cumulative_.back(); }
  bool closed() const noexcept { return closed_; }
  /// The point at arc length `s` (wrapped for a closed path, clamped for an open one).
  Eigen::Vector2d pointAt(double s) const noexcept;
  /// Arc length of the point nearest to `p` among s in [from, from + window].
  double nearestArcLength(const Eigen::Vector2d& p, double from, double window) const noexcept;
  const std::vector<Eigen::Vector2d>& waypoints() const noexcept { return points_; }

 private:
  std::vector<Eigen::Vector2d> points_;  // closed paths repeat the first point at the end
  std::vector<double> cumulative_;
  bool closed_;
};

/// Drives a differential-drive base along `path` with a pure-pursuit
/// controller from `start`, integrating the unicycle exactly over steps of
/// `step` until the path is done or `horizon` is reached. Deterministic: the
/// same inputs give the same samples.
std::vector<MotionSample> simulatePathFollowing(const WaypointPath& path, const Pose2D& start,
                                                const PathFollowingParameters& params, Duration step, Duration horizon);

/// Linear interpolation of a sampled motion (yaw along the shorter way);
/// clamped to the first and last samples.
MotionSample interpolateMotion(const std::vector<MotionSample>& samples, TimePoint t) noexcept;

}  // namespace usard
