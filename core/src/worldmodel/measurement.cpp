#include "usard/core/worldmodel/measurement.hpp"

#include <cmath>

#include <Eigen/Geometry>

namespace usard::worldmodel {
namespace {

Eigen::Matrix3d yawRotation(double yaw) {
  Eigen::Matrix3d r;
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}

/// d/dyaw of yawRotation(yaw).
Eigen::Matrix3d yawRotationDerivative(double yaw) {
  Eigen::Matrix3d r;
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  r << -s, -c, 0, c, -s, 0, 0, 0, 0;
  return r;
}

}  // namespace

Eigen::Matrix3d SensorMount::rotation() const noexcept {
  return (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Measurement toSpherical(const Eigen::Vector3d& p) noexcept {
  const double horizontal = std::hypot(p.x(), p.y());
  return {p.norm(), std::atan2(p.y(), p.x()), std::atan2(p.z(), horizontal)};
}

Eigen::Vector3d fromSpherical(const Measurement& z) noexcept {
  const double d = z[kDistance];
  const double ce = std::cos(z[kElevation]);
  return {d * ce * std::cos(z[kBearing]), d * ce * std::sin(z[kBearing]), d * std::sin(z[kElevation])};
}

Eigen::Matrix3d sphericalJacobian(const Eigen::Vector3d& p) noexcept {
  const double h2 = p.x() * p.x() + p.y() * p.y();
  const double h = std::sqrt(h2);
  const double d2 = h2 + p.z() * p.z();
  const double d = std::sqrt(d2);
  Eigen::Matrix3d j;
  j.row(kDistance) = p.transpose() / d;
  j.row(kBearing) << -p.y() / h2, p.x() / h2, 0.0;
  j.row(kElevation) << -p.x() * p.z() / (d2 * h), -p.y() * p.z() / (d2 * h), h / d2;
  return j;
}

Measurement innovation(const Measurement& z1, const Measurement& z2) noexcept {
  Measurement v = z1 - z2;
  v[kBearing] = normalizeAngle(v[kBearing]);
  return v;
}

SensorView::SensorView(const Pose2D& robot, const SensorMount& mount) noexcept
    : robot_(robot), mount_r_(mount.rotation()), mount_t_(mount.translation()) {
  const Eigen::Matrix3d robot_r = yawRotation(robot.yaw);
  sensor_from_map_r_ = (robot_r * mount_r_).transpose();
  map_from_sensor_t_ = robot_r * mount_t_ + Eigen::Vector3d(robot.x, robot.y, 0.0);
}

Eigen::Vector3d SensorView::toSensor(const Eigen::Vector3d& p_map) const noexcept {
  return sensor_from_map_r_ * (p_map - map_from_sensor_t_);
}

Eigen::Vector3d SensorView::toMap(const Eigen::Vector3d& p_sensor) const noexcept {
  return sensor_from_map_r_.transpose() * p_sensor + map_from_sensor_t_;
}

Measurement SensorView::project(const Eigen::Vector3d& p_map) const noexcept {
  return toSpherical(toSensor(p_map));
}

Eigen::Matrix3d SensorView::jacobianPosition(const Eigen::Vector3d& p_map) const noexcept {
  return sphericalJacobian(toSensor(p_map)) * sensor_from_map_r_;
}

Eigen::Matrix3d SensorView::jacobianRobot(const Eigen::Vector3d& p_map) const noexcept {
  // p_sensor = M^T (R(yaw)^T (p - t_robot) - t_mount).
  const Eigen::Vector3d p = toSensor(p_map);
  const Eigen::Matrix3d j_spherical = sphericalJacobian(p);
  const Eigen::Matrix3d robot_r = yawRotation(robot_.yaw);
  const Eigen::Vector3d relative = p_map - Eigen::Vector3d(robot_.x, robot_.y, 0.0);
  Eigen::Matrix3d dp;  // d p_sensor / d (x, y, yaw)
  dp.col(0) = -(mount_r_.transpose() * robot_r.transpose()).col(0);
  dp.col(1) = -(mount_r_.transpose() * robot_r.transpose()).col(1);
  dp.col(2) = mount_r_.transpose() * yawRotationDerivative(robot_.yaw).transpose() * relative;
  return j_spherical * dp;
}

Eigen::Vector3d SensorView::unproject(const Measurement& z) const noexcept {
  return toMap(fromSpherical(z));
}

Eigen::Matrix3d SensorView::jacobianUnprojectMeasurement(const Measurement& z) const noexcept {
  const double d = z[kDistance];
  const double ca = std::cos(z[kBearing]);
  const double sa = std::sin(z[kBearing]);
  const double ce = std::cos(z[kElevation]);
  const double se = std::sin(z[kElevation]);
  Eigen::Matrix3d j;                         // d p_sensor / d z
  j << ce * ca, -d * ce * sa, -d * se * ca,  //
      ce * sa, d * ce * ca, -d * se * sa,    //
      se, 0.0, d * ce;
  return sensor_from_map_r_.transpose() * j;
}

Eigen::Matrix3d SensorView::jacobianUnprojectRobot(const Measurement& z) const noexcept {
  // p_map = R(yaw) (M p_sensor + t_mount) + t_robot.
  const Eigen::Vector3d in_robot = mount_r_ * fromSpherical(z) + mount_t_;
  Eigen::Matrix3d j = Eigen::Matrix3d::Zero();
  j(0, 0) = 1.0;
  j(1, 1) = 1.0;
  j.col(2) = yawRotationDerivative(robot_.yaw) * in_robot;
  return j;
}

}  // namespace usard::worldmodel
