#include "usard/core/diff_drive_odometry.hpp"

#include <cmath>
#include <numbers>

#include <Eigen/Core>

namespace usard {

std::int64_t DiffDriveOdometry::wrappedDelta32(std::int64_t previous, std::int64_t current) noexcept {
  const auto prev32 = static_cast<std::uint32_t>(previous);
  const auto cur32 = static_cast<std::uint32_t>(current);
  return static_cast<std::int32_t>(cur32 - prev32);  // two's complement wrap
}

void DiffDriveOdometry::reset(const Pose2D& pose) noexcept {
  estimate_.pose = pose;
  estimate_.covariance.setZero();
  distance_m_ = 0.0;
}

void DiffDriveOdometry::update(std::int64_t left_ticks, std::int64_t right_ticks) noexcept {
  if (!last_left_ || !last_right_) {
    last_left_ = left_ticks;
    last_right_ = right_ticks;
    return;
  }
  const double metres_per_tick =
      2.0 * std::numbers::pi * params_.wheel_radius_m / static_cast<double>(params_.ticks_per_revolution);
  const double d_left = static_cast<double>(wrappedDelta32(*last_left_, left_ticks)) * metres_per_tick;
  const double d_right = static_cast<double>(wrappedDelta32(*last_right_, right_ticks)) * metres_per_tick;
  last_left_ = left_ticks;
  last_right_ = right_ticks;

  const double d_centre = 0.5 * (d_left + d_right);
  const double d_yaw = (d_right - d_left) / params_.track_width_m;
  Pose2D& p = estimate_.pose;
  const double mid_yaw = p.yaw + 0.5 * d_yaw;  // second-order (midpoint) integration
  const double c = std::cos(mid_yaw);
  const double s = std::sin(mid_yaw);

  // Jacobians of the motion with respect to the pose and to the wheel travels.
  Eigen::Matrix3d f_pose = Eigen::Matrix3d::Identity();
  f_pose(0, 2) = -d_centre * s;
  f_pose(1, 2) = d_centre * c;
  Eigen::Matrix<double, 3, 2> f_wheels;
  const double b = params_.track_width_m;
  f_wheels << 0.5 * c + d_centre * s / (2.0 * b), 0.5 * c - d_centre * s / (2.0 * b),
      0.5 * s - d_centre * c / (2.0 * b), 0.5 * s + d_centre * c / (2.0 * b), -1.0 / b, 1.0 / b;
  const double k = params_.wheel_noise_per_m;
  Eigen::Matrix2d wheel_cov = Eigen::Matrix2d::Zero();
  wheel_cov(0, 0) = k * k * std::fabs(d_left);
  wheel_cov(1, 1) = k * k * std::fabs(d_right);

  estimate_.covariance =
      f_pose * estimate_.covariance * f_pose.transpose() + f_wheels * wheel_cov * f_wheels.transpose();
  p.x += d_centre * c;
  p.y += d_centre * s;
  p.yaw = normalizeAngle(p.yaw + d_yaw);
  distance_m_ += std::fabs(d_centre);
}

}  // namespace usard
