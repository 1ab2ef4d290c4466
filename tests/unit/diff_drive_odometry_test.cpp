#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <Eigen/Cholesky>

#include "usard/core/diff_drive_odometry.hpp"

namespace usard {
namespace {

DiffDriveParameters params() {
  DiffDriveParameters p;
  p.wheel_radius_m = 0.1;
  p.track_width_m = 0.5;
  p.ticks_per_revolution = 1000;
  p.wheel_noise_per_m = 0.02;
  return p;
}

std::int64_t ticksFor(double metres) {
  return static_cast<std::int64_t>(std::llround(metres / (2 * std::numbers::pi * 0.1) * 1000));
}

TEST(DiffDriveOdometry, FirstUpdateOnlyLatches) {
  DiffDriveOdometry odo(params());
  odo.update(123456, -98765);
  EXPECT_EQ(odo.estimate().pose.x, 0.0);
  EXPECT_EQ(odo.estimate().pose.y, 0.0);
}

TEST(DiffDriveOdometry, StraightLine) {
  DiffDriveOdometry odo(params());
  odo.update(0, 0);
  for (int i = 1; i <= 10; ++i) odo.update(ticksFor(0.1 * i), ticksFor(0.1 * i));
  EXPECT_NEAR(odo.estimate().pose.x, 1.0, 1e-3);
  EXPECT_NEAR(odo.estimate().pose.y, 0.0, 1e-9);
  EXPECT_NEAR(odo.estimate().pose.yaw, 0.0, 1e-9);
  EXPECT_NEAR(odo.distanceTravelledM(), 1.0, 1e-3);
}

TEST(DiffDriveOdometry, TurnOnTheSpotByHalfATurn) {
  DiffDriveOdometry odo(params());
  odo.update(0, 0);
  const double arc = std::numbers::pi * 0.25;  // half a turn: each wheel travels pi * track / 2
  for (int i = 1; i <= 100; ++i) odo.update(ticksFor(-arc * i / 100), ticksFor(arc * i / 100));
  EXPECT_NEAR(std::fabs(odo.estimate().pose.yaw), std::numbers::pi, 5e-3);
  EXPECT_NEAR(odo.estimate().pose.x, 0.0, 1e-6);
}

TEST(DiffDriveOdometry, FollowsACircle) {
  DiffDriveOdometry odo(params());
  const double radius = 2.0, half_track = 0.25;
  odo.update(0, 0);
  const int steps = 2000;
  for (int i = 1; i <= steps; ++i) {
    const double angle = 2 * std::numbers::pi * i / steps;
    odo.update(ticksFor((radius - half_track) * angle), ticksFor((radius + half_track) * angle));
  }
  // A full circle ends where it began.
  EXPECT_NEAR(odo.estimate().pose.x, 0.0, 0.01);
  EXPECT_NEAR(odo.estimate().pose.y, 0.0, 0.01);
  EXPECT_NEAR(odo.estimate().pose.yaw, 0.0, 0.01);
}

TEST(DiffDriveOdometry, PositionRegisterWrapsAt32Bits) {
  EXPECT_EQ(DiffDriveOdometry::wrappedDelta32(0x7FFFFFF0LL, -0x7FFFFFF0LL), 0x20);
  EXPECT_EQ(DiffDriveOdometry::wrappedDelta32(0xFFFFFFF0LL, 0x10LL), 0x20);
  EXPECT_EQ(DiffDriveOdometry::wrappedDelta32(0x10LL, 0xFFFFFFF0LL), -0x20);
  DiffDriveOdometry odo(params());
  odo.update(0xFFFFFF00LL, 0xFFFFFF00LL);
  odo.update(0xFFFFFF00LL + 1000, 0xFFFFFF00LL + 1000);  // crosses 2^32
  EXPECT_NEAR(odo.estimate().pose.x, 2 * std::numbers::pi * 0.1, 1e-9);
}

TEST(DiffDriveOdometry, CovarianceGrowsWithDistanceAndStaysSymmetric) {
  DiffDriveOdometry odo(params());
  odo.update(0, 0);
  double last_trace = 0;
  for (int i = 1; i <= 50; ++i) {
    odo.update(ticksFor(0.1 * i), ticksFor(0.11 * i));
    const auto& c = odo.estimate().covariance;
    EXPECT_GT(c.trace(), last_trace);
    last_trace = c.trace();
    EXPECT_TRUE(c.isApprox(c.transpose(), 1e-12));
    // Positive semi-definite: LDLT's pivots are all >= 0 (cheaper to compile
    // than <Eigen/Eigenvalues>' general solver, which cost this file 47 s).
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(c);
    ASSERT_EQ(ldlt.info(), Eigen::Success);
    EXPECT_GE(ldlt.vectorD().minCoeff(), -1e-12);
  }
}

}  // namespace
}  // namespace usard
