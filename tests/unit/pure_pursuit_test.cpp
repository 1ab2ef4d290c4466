#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "usard/core/pure_pursuit.hpp"

namespace usard {
namespace {

double distanceToPath(const WaypointPath& path, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (double s = 0; s <= path.length(); s += 0.01) best = std::min(best, (path.pointAt(s) - p).norm());
  return best;
}

WaypointPath square() {
  return WaypointPath({{0, 0}, {4, 0}, {4, 4}, {0, 4}}, true);
}

TEST(WaypointPath, ArcLengthLookup) {
  const WaypointPath p = square();
  EXPECT_DOUBLE_EQ(p.length(), 16.0);
  EXPECT_TRUE(p.pointAt(2.0).isApprox(Eigen::Vector2d(2, 0)));
  EXPECT_TRUE(p.pointAt(6.0).isApprox(Eigen::Vector2d(4, 2)));
  EXPECT_TRUE(p.pointAt(18.0).isApprox(Eigen::Vector2d(2, 0))) << "a closed path wraps";
  const WaypointPath open({{0, 0}, {1, 0}}, false);
  EXPECT_TRUE(open.pointAt(5.0).isApprox(Eigen::Vector2d(1, 0))) << "an open path clamps";
}

TEST(PathFollowing, DrivesAClosedLoopWithinItsLimits) {
  PathFollowingParameters params;
  params.lookahead_m = 0.5;
  params.max_speed_m_s = 0.5;
  params.max_yaw_rate_rad_s = 1.0;
  params.max_acceleration_m_s2 = 0.5;
  params.laps = 1;
  const WaypointPath path = square();
  const auto step = std::chrono::milliseconds(10);
  const auto samples = simulatePathFollowing(path, {0, 0, 0}, params, step, std::chrono::seconds(80));
  ASSERT_FALSE(samples.empty());
  double max_error = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    EXPECT_LE(s.speed_m_s, params.max_speed_m_s + 1e-9);
    EXPECT_LE(std::fabs(s.yaw_rate_rad_s), params.max_yaw_rate_rad_s + 1e-9);
    if (i > 0) {
      EXPECT_LE(std::fabs(s.speed_m_s - samples[i - 1].speed_m_s), 0.5 * 0.01 + 1e-9);
    }
    max_error = std::max(max_error, distanceToPath(path, {s.pose.x, s.pose.y}));
  }
  EXPECT_LT(max_error, 0.35) << "pure pursuit cuts corners by less than the lookahead";
  // One lap: the robot ends where it started, and stands still.
  const auto& last = samples.back();
  EXPECT_NEAR(last.pose.x, 0.0, 0.2);
  EXPECT_NEAR(last.pose.y, 0.0, 0.2);
  EXPECT_EQ(last.speed_m_s, 0.0);
  // It took about as long as the path at top speed, plus corners and braking.
  std::size_t moving_until = 0;
  for (std::size_t i = 0; i < samples.size(); ++i)
    if (samples[i].speed_m_s > 0) moving_until = i;
  const double lap_s = static_cast<double>(moving_until) * 0.01;
  EXPECT_GT(lap_s, 16.0 / 0.5);
  EXPECT_LT(lap_s, 60.0);
}

TEST(PathFollowing, OpenPathEndsAtTheLastWaypoint) {
  const WaypointPath path({{0, 0}, {3, 0}, {3, 2}}, false);
  const auto samples =
      simulatePathFollowing(path, {0, 0, 0}, {}, std::chrono::milliseconds(10), std::chrono::seconds(40));
  EXPECT_NEAR(samples.back().pose.x, 3.0, 0.1);
  EXPECT_NEAR(samples.back().pose.y, 2.0, 0.1);
  EXPECT_EQ(samples.back().speed_m_s, 0.0);
}

TEST(PathFollowing, TurnsOnTheSpotTowardsATargetBehind) {
  const WaypointPath path({{0, 0}, {-3, 0}}, false);
  const auto samples =
      simulatePathFollowing(path, {0, 0, 0}, {}, std::chrono::milliseconds(10), std::chrono::seconds(30));
  EXPECT_NEAR(samples.back().pose.x, -3.0, 0.15);
  EXPECT_LT(std::fabs(samples.back().pose.y), 0.3);
}

TEST(PathFollowing, IsDeterministic) {
  const auto a =
      simulatePathFollowing(square(), {0, 0, 0}, {}, std::chrono::milliseconds(10), std::chrono::seconds(20));
  const auto b =
      simulatePathFollowing(square(), {0, 0, 0}, {}, std::chrono::milliseconds(10), std::chrono::seconds(20));
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].pose.x, b[i].pose.x);
    ASSERT_EQ(a[i].pose.yaw, b[i].pose.yaw);
  }
}

TEST(InterpolateMotion, BetweenAndBeyondSamples) {
  std::vector<MotionSample> s{{TimePoint{}, {0, 0, 3.0}, 0, 0}, {timeFromNanos(1'000'000'000), {1, 2, -3.0}, 1, 0.5}};
  const auto mid = interpolateMotion(s, timeFromNanos(500'000'000));
  EXPECT_NEAR(mid.pose.x, 0.5, 1e-12);
  EXPECT_NEAR(mid.pose.y, 1.0, 1e-12);
  EXPECT_NEAR(std::fabs(mid.pose.yaw), 3.14159, 1e-3) << "yaw goes the short way across +-pi";
  EXPECT_EQ(interpolateMotion(s, timeFromNanos(5'000'000'000)).pose.x, 1.0);
}

}  // namespace
}  // namespace usard
