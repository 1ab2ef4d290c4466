#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "usard/core/worldmodel/measurement.hpp"

namespace usard::worldmodel {
namespace {

/// Central differences of f at x, column by column.
template <typename F>
Eigen::Matrix3d numericJacobian(F f, const Eigen::Vector3d& x, bool wrap_bearing) {
  Eigen::Matrix3d j;
  constexpr double kStep = 1e-6;
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d plus = x;
    Eigen::Vector3d minus = x;
    plus[c] += kStep;
    minus[c] -= kStep;
    Eigen::Vector3d d = f(plus) - f(minus);
    if (wrap_bearing) d[kBearing] = normalizeAngle(d[kBearing]);
    j.col(c) = d / (2 * kStep);
  }
  return j;
}

SensorMount cameraMount() {
  SensorMount m;
  m.x_m = 0.2;
  m.y_m = -0.05;
  m.z_m = 0.55;
  m.yaw_rad = 0.1;
  m.pitch_rad = 0.15;  // looking a little down
  m.roll_rad = 0.02;
  return m;
}

TEST(WorldModelMeasurement, HandComputedProjection) {
  // Robot at (1, 2) facing +y; a sensor 0.5 m up, straight ahead. A point
  // 3 m ahead of the robot and 0.5 m left of it, at 1.5 m height.
  SensorMount mount;
  mount.z_m = 0.5;
  const SensorView view({1.0, 2.0, std::numbers::pi / 2}, mount);
  const Measurement z = view.project({0.5, 5.0, 1.5});
  EXPECT_NEAR(z[kDistance], std::sqrt(9.0 + 0.25 + 1.0), 1e-12);
  EXPECT_NEAR(z[kBearing], std::atan2(0.5, 3.0), 1e-12);
  EXPECT_NEAR(z[kElevation], std::atan2(1.0, std::hypot(3.0, 0.5)), 1e-12);
  EXPECT_TRUE(view.origin().isApprox(Eigen::Vector3d(1.0, 2.0, 0.5)));
}

TEST(WorldModelMeasurement, UnprojectInvertsProjectAndBearingsWrap) {
  const SensorView view({-3.0, 4.0, 2.8}, cameraMount());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-6.0, 6.0);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), 0.2 * u(rng));
    if ((p - view.origin()).norm() < 0.3) continue;
    EXPECT_TRUE(view.unproject(view.project(p)).isApprox(p, 1e-9)) << p.transpose();
  }
  const Measurement v = innovation({1.0, 3.1, 0.0}, {1.0, -3.1, 0.0});
  EXPECT_NEAR(v[kBearing], 6.2 - 2 * std::numbers::pi, 1e-12);
}

TEST(WorldModelMeasurement, AnalyticJacobiansMatchNumericDifferentiation) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  for (int i = 0; i < 100; ++i) {
    const Pose2D robot{u(rng), u(rng), normalizeAngle(u(rng))};
    const SensorView view(robot, cameraMount());
    const Eigen::Vector3d p = view.toMap(Eigen::Vector3d(1.0 + std::abs(u(rng)), u(rng), 0.3 * u(rng)));
    const Eigen::Matrix3d hx = view.jacobianPosition(p);
    const Eigen::Matrix3d hx_numeric =
        numericJacobian([&](const Eigen::Vector3d& x) { return view.project(x); }, p, true);
    EXPECT_TRUE(hx.isApprox(hx_numeric, 1e-6)) << hx << "\nvs\n" << hx_numeric;

    const Eigen::Matrix3d hy = view.jacobianRobot(p);
    const Eigen::Matrix3d hy_numeric = numericJacobian(
        [&](const Eigen::Vector3d& y) {
          return SensorView({y[0], y[1], y[2]}, cameraMount()).project(p);
        },
        Eigen::Vector3d(robot.x, robot.y, robot.yaw), true);
    EXPECT_TRUE(hy.isApprox(hy_numeric, 1e-6)) << hy << "\nvs\n" << hy_numeric;

    const Measurement z = view.project(p);
    const Eigen::Matrix3d g = view.jacobianUnprojectMeasurement(z);
    const Eigen::Matrix3d g_numeric =
        numericJacobian([&](const Eigen::Vector3d& zz) { return view.unproject(zz); }, z, false);
    EXPECT_TRUE(g.isApprox(g_numeric, 1e-6)) << g << "\nvs\n" << g_numeric;
    EXPECT_TRUE((g * hx).isApprox(Eigen::Matrix3d::Identity(), 1e-9)) << "the inverse's Jacobian inverts h's";

    const Eigen::Matrix3d gy = view.jacobianUnprojectRobot(z);
    const Eigen::Matrix3d gy_numeric = numericJacobian(
        [&](const Eigen::Vector3d& y) {
          return SensorView({y[0], y[1], y[2]}, cameraMount()).unproject(z);
        },
        Eigen::Vector3d(robot.x, robot.y, robot.yaw), false);
    EXPECT_TRUE(gy.isApprox(gy_numeric, 1e-6)) << gy << "\nvs\n" << gy_numeric;
  }
}

}  // namespace
}  // namespace usard::worldmodel
