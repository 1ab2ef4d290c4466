#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "usard/core/state/pose_history.hpp"

namespace usard::state {
namespace {

PoseWithCovariance2D poseAt(double x, double y, double yaw, double variance) {
  PoseWithCovariance2D p;
  p.pose = {x, y, yaw};
  p.covariance = Eigen::Matrix3d::Identity() * variance;
  return p;
}

TEST(PoseHistory, InterpolatesPositionCovarianceAndYawAlongTheShorterArc) {
  PoseHistory h;
  EXPECT_FALSE(h.at(0.0)) << "empty";
  h.add(1.0, poseAt(0.0, 0.0, std::numbers::pi - 0.1, 0.01));
  h.add(2.0, poseAt(2.0, -4.0, -std::numbers::pi + 0.1, 0.03));
  const auto mid = h.at(1.25);
  ASSERT_TRUE(mid);
  EXPECT_NEAR(mid->pose.x, 0.5, 1e-12);
  EXPECT_NEAR(mid->pose.y, -1.0, 1e-12);
  // From pi-0.1 to -pi+0.1 the short way is +0.2 through pi, not -6.08.
  EXPECT_NEAR(mid->pose.yaw, std::numbers::pi - 0.05, 1e-12);
  EXPECT_NEAR(mid->covariance(0, 0), 0.015, 1e-12);
  EXPECT_NEAR(mid->covariance(0, 1), 0.0, 1e-12);
  const auto exact = h.at(2.0);
  ASSERT_TRUE(exact);
  EXPECT_EQ(exact->pose.x, 2.0);
  EXPECT_FALSE(h.at(0.999)) << "before the oldest pose";
  EXPECT_FALSE(h.at(2.001)) << "after the newest pose";
  ASSERT_TRUE(h.at(2.05, 0.1)) << "within the extrapolation allowed: the newest pose";
  EXPECT_EQ(h.at(2.05, 0.1)->pose.x, 2.0);
  EXPECT_FALSE(h.at(2.2, 0.1));
  EXPECT_FALSE(h.at(std::nan(""))) << "not a time";
}

TEST(PoseHistory, AnOlderTimeIsCountedAndIgnoredAndAnEqualOneReplaces) {
  PoseHistory h;
  h.add(1.0, poseAt(1.0, 0.0, 0.0, 0.01));
  h.add(0.5, poseAt(9.0, 0.0, 0.0, 0.01));
  EXPECT_EQ(h.outOfOrder(), 1U);
  EXPECT_EQ(h.size(), 1U);
  h.add(1.0, poseAt(3.0, 0.0, 0.0, 0.01));
  EXPECT_EQ(h.size(), 1U);
  EXPECT_EQ(h.at(1.0)->pose.x, 3.0);
  h.clear();
  EXPECT_TRUE(h.empty());
}

TEST(PoseHistory, WhenFullTheOldestPoseGoes) {
  PoseHistory h;
  const std::size_t n = PoseHistory::kCapacity + 10;
  for (std::size_t i = 0; i < n; ++i) h.add(static_cast<double>(i) * 0.005, poseAt(static_cast<double>(i), 0, 0, 0));
  EXPECT_EQ(h.size(), PoseHistory::kCapacity);
  EXPECT_DOUBLE_EQ(h.oldestTime(), 10 * 0.005);
  EXPECT_DOUBLE_EQ(h.newestTime(), static_cast<double>(n - 1) * 0.005);
  EXPECT_FALSE(h.at(9 * 0.005));
  // Every stored pose is found where it was put, across the ring's wrap.
  for (std::size_t i = 10; i < n; i += 97) {
    const auto p = h.at(static_cast<double>(i) * 0.005);
    ASSERT_TRUE(p) << i;
    EXPECT_NEAR(p->pose.x, static_cast<double>(i), 1e-9) << i;
  }
  const auto between = h.at((static_cast<double>(n) - 1.5) * 0.005);
  ASSERT_TRUE(between);
  EXPECT_NEAR(between->pose.x, static_cast<double>(n) - 1.5, 1e-9);
}

}  // namespace
}  // namespace usard::state
