#pragma once

#include <Eigen/Core>

namespace usard {

/// A planar pose in the map frame: x, y [m], yaw [rad] counter-clockwise.
struct Pose2D {
  double x{0.0};
  double y{0.0};
  double yaw{0.0};
};

/// A pose with its 3x3 covariance over (x, y, yaw).
struct PoseWithCovariance2D {
  Pose2D pose;
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
};

/// Wraps an angle into (-pi, pi].
double normalizeAngle(double radians) noexcept;

}  // namespace usard
