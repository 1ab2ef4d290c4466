// Offline SLAM goes by scan index and node id, never by time: a log whose
// times are all 0 gives the same trajectory, loop-closure corrections
// included, as the same log with proper times.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "slam_test_world.hpp"
#include "usard/core/slam/carmen_log.hpp"
#include "usard/core/slam/trajectory_metrics.hpp"
#include "usard/hal/sim/scenario_generator.hpp"
#include "usard/tools/offline_slam.hpp"
#include "usard/tools/simulated_log.hpp"

namespace usard::tools {
namespace {

using slam::testing::Segment;

/// A ring corridor 2 m wide around a 16 m x 16 m block, with alcoves and
/// pillars along it: a loop the robot closes after one lap.
std::vector<Segment> ringCorridor() {
  std::vector<Segment> w;
  const auto box = [&](double x0, double y0, double x1, double y1) { slam::testing::addBox(w, x0, y0, x1, y1); };
  box(-10, -10, 10, 10);
  box(-8, -8, 8, 8);
  for (int k = -3; k <= 3; k += 2) {
    box(2.5 * k - 0.2, -9.9, 2.5 * k + 0.2, -9.5);  // pillars on each side, staggered
    box(9.5, 2.5 * k + 0.5, 9.9, 2.5 * k + 0.9);
    box(2.5 * k + 0.7, 9.5, 2.5 * k + 1.1, 9.9);
    box(-9.9, 2.5 * k - 0.6, -9.5, 2.5 * k - 0.2);
  }
  return w;
}

/// The corridor's centre line, 0.25 m a scan, a lap and a quarter.
std::vector<Pose2D> lapAndAQuarter() {
  std::vector<Pose2D> path;
  const std::array<Eigen::Vector2d, 4> corners{Eigen::Vector2d{-9, -9}, {9, -9}, {9, 9}, {-9, 9}};
  for (int side = 0; side < 5; ++side) {
    const Eigen::Vector2d a = corners[static_cast<std::size_t>(side % 4)];
    const Eigen::Vector2d b = corners[static_cast<std::size_t>((side + 1) % 4)];
    const double yaw = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (int i = 0; i < 72; ++i) {
      const Eigen::Vector2d p = a + (b - a) * (i / 72.0);
      path.push_back({p.x(), p.y(), yaw});
    }
  }
  return path;
}

slam::CarmenLog syntheticLog(bool zero_times) {
  const auto world = ringCorridor();
  const auto path = lapAndAQuarter();
  slam::CarmenLog log;
  std::mt19937 rng(3);
  std::normal_distribution<double> range_noise(0.0, 0.01);
  Pose2D odometry = path.front();
  for (std::size_t i = 0; i < path.size(); ++i) {
    if (i > 0) {
      // Wheel odometry that overestimates turns and distance a little.
      Pose2D d = slam::between(path[i - 1], path[i]);
      d.x *= 1.02;
      d.yaw = d.yaw * 1.05 + 0.004;
      odometry = slam::compose(odometry, d);
    }
    slam::CarmenLaserScan scan;
    scan.time_s = zero_times ? 0.0 : 10.0 + 0.1 * static_cast<double>(i);
    const auto geometry = slam::carmenBeamGeometry(180);
    for (int b = 0; b < 180; ++b) {
      const double r = slam::testing::castRay(
          world, {path[i].x, path[i].y}, path[i].yaw + geometry.angle_min_rad + b * geometry.angle_increment_rad, 8.0);
      scan.ranges_m.push_back(std::isfinite(r) ? static_cast<float>(r + range_noise(rng)) : 81.83F);
    }
    scan.odometry = odometry;
    scan.pose = odometry;
    log.scans.push_back(std::move(scan));
  }
  return log;
}

TEST(OfflineSlam, ALogWhoseTimesAreAllZeroGivesTheSameCorrectedTrajectory) {
  OfflineSlamOptions o;
  o.front_end.submap_scans = 3;
  o.pose_graph.loop_node_stride = 1;
  o.optimize_every_n_nodes = 10;
  const auto run = [&](bool zero_times) {
    slam::ScanMatchingFrontEnd front_end(o.front_end);
    return runOfflineSlam(syntheticLog(zero_times), o, front_end);
  };
  const OfflineSlamResult timed = run(false);
  const OfflineSlamResult zeros = run(true);
  EXPECT_TRUE(timed.timestamps.usable());
  EXPECT_FALSE(zeros.timestamps.usable());
  EXPECT_EQ(zeros.timestamps.describe(), "all 360 times are equal");
  ASSERT_EQ(timed.trajectory.size(), zeros.trajectory.size());
  // Loop closure corrected the scans, and by different amounts along the
  // lap: a correction looked up by time would give all of them one node's.
  ASSERT_GT(timed.pose_graph.loop_closures, 0U);
  double least = 1e9, most = 0.0;
  for (std::size_t i = 0; i < timed.trajectory.size(); ++i) {
    const Pose2D& a = timed.trajectory[i].pose;
    const Pose2D& b = timed.front_end_trajectory[i].pose;
    const double moved = std::hypot(a.x - b.x, a.y - b.y);
    least = std::min(least, moved);
    most = std::max(most, moved);
  }
  EXPECT_GT(most - least, 0.02) << "the corrections differ along the lap";
  for (std::size_t i = 0; i < timed.trajectory.size(); ++i) {
    EXPECT_NEAR(zeros.trajectory[i].pose.x, timed.trajectory[i].pose.x, 1e-9) << i;
    EXPECT_NEAR(zeros.trajectory[i].pose.y, timed.trajectory[i].pose.y, 1e-9) << i;
    EXPECT_NEAR(zeros.trajectory[i].pose.yaw, timed.trajectory[i].pose.yaw, 1e-9) << i;
  }
}

/// The front end's ATE on a generated building's log, recorded as the
/// generated-building suite records it.
double frontEndAteOnBuilding(std::uint64_t seed, const slam::FrontEndOptions& front_end) {
  const auto generated = hal::sim::generateScenario(seed);
  const auto scenario = hal::sim::loadScenarioText(generated.yaml, "generated");
  EXPECT_TRUE(scenario.has_value());
  const auto world = hal::sim::SimWorld::fromScenario(*scenario, std::chrono::hours(6));
  EXPECT_TRUE(world.has_value());
  const SimulatedLog log = simulateCarmenLog(*world, buildingLogOptions(seed));
  // Through the text the suite writes: the same rounded ranges and poses.
  const auto parsed = slam::parseCarmenLog(formatCarmenLog(log, "test"), "building");
  EXPECT_TRUE(parsed.has_value());
  OfflineSlamOptions options;
  options.front_end = front_end;
  options.loop_closure = false;
  slam::ScanMatchingFrontEnd fe(options.front_end);
  const OfflineSlamResult result = runOfflineSlam(*parsed, options, fe, {});
  std::vector<Pose2D> est, ref;
  for (std::size_t i = 0; i < result.trajectory.size(); ++i) {
    est.push_back(result.trajectory[i].pose);
    ref.push_back(log.reference[i].pose);
  }
  return slam::absoluteTrajectoryError(est, ref).rmse_m;
}

TEST(OfflineSlam, InAGeneratedBuildingsCorridorAnAmbiguousSearchIsNotTaken) {
  // Development building 1004: a long corridor across the building where
  // the correlative search, taking the best of near-equal poses along it,
  // moved the robot 2.5 m.
  slam::FrontEndOptions without;
  without.search_ambiguity_radius_m = 0.0;
  const slam::FrontEndOptions with;  // the default keeps the test on
  ASSERT_GT(with.search_ambiguity_radius_m, 0.0);
  const double ate_without = frontEndAteOnBuilding(1004, without);
  const double ate_with = frontEndAteOnBuilding(1004, with);
  // Without the test this run is off by 2.5 m on x86-64; how far depends
  // on rounding, so only the default's result is asserted.
  EXPECT_LT(ate_with, 0.1) << "without the ambiguity test: " << ate_without << " m";
  std::printf("building 1004, front end: %.3f m with the ambiguity test, %.3f m without\n", ate_with, ate_without);
}

TEST(OfflineSlam, SmallLoopClosureSubmapsLeaveTheFrontEndItsOwnMatchingMap) {
  // Development building 1005: matched against submaps of 3 to 6 scans, the
  // front end lost the walls it had just passed and drifted.
  slam::FrontEndOptions small;
  small.submap_scans = 3;
  small.matching_scans = 0;
  slam::FrontEndOptions own = small;
  own.matching_scans = 25;
  const double ate_small = frontEndAteOnBuilding(1005, small);
  const double ate_own = frontEndAteOnBuilding(1005, own);
  std::printf("building 1005, front end with 3-scan submaps: %.3f m matched against them, %.3f m against its own map\n",
              ate_small, ate_own);
  EXPECT_LT(ate_own, 0.05);
  EXPECT_LT(ate_own, ate_small);
}

}  // namespace
}  // namespace usard::tools
