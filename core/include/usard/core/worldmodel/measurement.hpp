#pragma once

// The world model's measurement: an object seen by a sensor on the robot as
// z = [distance, bearing, elevation] in the sensor's frame (x forward, y
// left, z up: bearing counter-clockwise from x, elevation up from the x-y
// plane). h(x, y) projects an object's map position x into the sensor from
// the robot's planar pose y; its Jacobians are analytic.

#include <Eigen/Core>

#include "usard/core/pose.hpp"

namespace usard::worldmodel {

/// A sensor's pose on the robot: position [m] and yaw, pitch, roll [rad]
/// (z-y-x, from the robot's frame to the sensor's).
struct SensorMount {
  double x_m{0}, y_m{0}, z_m{0};
  double yaw_rad{0}, pitch_rad{0}, roll_rad{0};

  /// The sensor's axes in the robot frame (columns x, y, z).
  [[nodiscard]] Eigen::Matrix3d rotation() const noexcept;
  [[nodiscard]] Eigen::Vector3d translation() const noexcept { return {x_m, y_m, z_m}; }
};

using Measurement = Eigen::Vector3d;  ///< distance [m], bearing [rad], elevation [rad]
enum MeasurementIndex : int { kDistance = 0, kBearing = 1, kElevation = 2 };

/// A point in the sensor frame as [d, alpha, beta] and back.
[[nodiscard]] Measurement toSpherical(const Eigen::Vector3d& p_sensor) noexcept;
[[nodiscard]] Eigen::Vector3d fromSpherical(const Measurement& z) noexcept;

/// The map-to-sensor transform for one robot pose and one mount.
class SensorView {
 public:
  SensorView(const Pose2D& robot, const SensorMount& mount) noexcept;

  [[nodiscard]] Eigen::Vector3d toSensor(const Eigen::Vector3d& p_map) const noexcept;
  [[nodiscard]] Eigen::Vector3d toMap(const Eigen::Vector3d& p_sensor) const noexcept;
  /// The sensor's origin in the map frame.
  [[nodiscard]] Eigen::Vector3d origin() const noexcept { return map_from_sensor_t_; }

  /// h(x, y): the measurement of an object at `p_map`.
  [[nodiscard]] Measurement project(const Eigen::Vector3d& p_map) const noexcept;
  /// dh/dx at `p_map` (3x3). Undefined at the sensor's origin and straight
  /// above or below it, where the angles are not defined.
  [[nodiscard]] Eigen::Matrix3d jacobianPosition(const Eigen::Vector3d& p_map) const noexcept;
  /// dh/dy at `p_map`, y = (x, y, yaw) of the robot (3x3).
  [[nodiscard]] Eigen::Matrix3d jacobianRobot(const Eigen::Vector3d& p_map) const noexcept;

  /// The inverse: the map point that gives z, and its Jacobians in z and
  /// in the robot pose (for a new object's covariance).
  [[nodiscard]] Eigen::Vector3d unproject(const Measurement& z) const noexcept;
  [[nodiscard]] Eigen::Matrix3d jacobianUnprojectMeasurement(const Measurement& z) const noexcept;
  [[nodiscard]] Eigen::Matrix3d jacobianUnprojectRobot(const Measurement& z) const noexcept;

 private:
  Pose2D robot_;
  Eigen::Matrix3d sensor_from_map_r_;  ///< rotates map vectors into the sensor frame
  Eigen::Matrix3d mount_r_;            ///< the sensor's axes in the robot frame
  Eigen::Vector3d mount_t_;
  Eigen::Vector3d map_from_sensor_t_;
};

/// dz/dp for a point p in the sensor frame (3x3).
[[nodiscard]] Eigen::Matrix3d sphericalJacobian(const Eigen::Vector3d& p_sensor) noexcept;

/// z1 - z2 with the bearing difference wrapped into (-pi, pi].
[[nodiscard]] Measurement innovation(const Measurement& z1, const Measurement& z2) noexcept;

}  // namespace usard::worldmodel
