// The loop-closure thread's hand-over: nodes and submaps in, corrections
// out, the overflow policy, and the map rebuilt from the optimised graph.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "slam_test_world.hpp"
#include "usard/core/slam/trajectory_metrics.hpp"
#include "usard/daemon/loop_closure_worker.hpp"

namespace usard::daemon {
namespace {

using slam::testing::roomWorld;
using slam::testing::scanFrom;

LoopClosureNode nodeAt(double t, const Pose2D& local, const Pose2D& truth, int submap, const Pose2D& origin) {
  LoopClosureNode n;
  n.time_s = t;
  n.local_pose = local;
  n.into[0] = {submap, origin};
  n.into_count = 1;
  const auto points = scanFrom(roomWorld(), truth);
  for (const auto& p : points) {
    n.x[n.point_count] = static_cast<float>(p.x());
    n.y[n.point_count] = static_cast<float>(p.y());
    ++n.point_count;
  }
  return n;
}

TEST(LoopClosureWorker, AFullQueueDropsTheNewestNodeAndCountsIt) {
  LoopClosureWorker::Options o;
  o.node_queue_capacity = 4;
  LoopClosureWorker worker(o);
  for (int i = 0; i < 6; ++i) {
    const bool pushed = worker.pushNode(nodeAt(i, {0.1 * i, 0, 0}, {0.1 * i, 0, 0}, 0, {}));
    EXPECT_EQ(pushed, i < 4) << i;
  }
  EXPECT_EQ(worker.nodeQueueStats().overflows, 2U);
  std::jthread thread([&](const std::stop_token& st) { worker.run(st); });
  thread.request_stop();
  worker.wake();
  thread.join();
  EXPECT_EQ(worker.nodeCount(), 4U) << "the queued nodes are drained before the thread ends";
  EXPECT_EQ(worker.report().nodes_received, 4U);
}

TEST(LoopClosureWorker, HandsBackTheCorrectionThatRemovesADrift) {
  // Around the room twice; the front end's frame has drifted by a constant
  // 0.4 m and 5 degrees since submap 2 (a jump it could not see).
  LoopClosureWorker::Options o;
  o.optimize_every_n_nodes = 10;
  o.graph.loop_node_stride = 1;
  LoopClosureWorker worker(o);
  std::jthread thread([&](const std::stop_token& st) { worker.run(st); });
  const Pose2D drift{0.4, -0.2, 5.0 * std::numbers::pi / 180};
  slam::FrontEndOptions fe;
  std::shared_ptr<slam::Submap> current;
  std::vector<Pose2D> truth;
  for (int i = 0; i < 60; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 30.0;
    const Pose2D t{2.5 * std::cos(a) - 0.5, 2.0 * std::sin(a), normalizeAngle(a + std::numbers::pi / 2)};
    truth.push_back(t);
    const Pose2D local = i >= 20 ? slam::compose(drift, t) : t;
    if (i % 10 == 0) {
      if (current) {
        current->finished = true;
        ASSERT_TRUE(worker.pushSubmap(current));
      }
      current =
          std::make_shared<slam::Submap>(slam::Submap{i / 10, local, slam::MultiResolutionMap(fe.grid, 3), 0, false});
    }
    const auto pts = scanFrom(roomWorld(), t);
    std::vector<Eigen::Vector2d> w;
    for (const auto& q : pts) {
      w.emplace_back(std::cos(local.yaw) * q.x() - std::sin(local.yaw) * q.y() + local.x,
                     std::sin(local.yaw) * q.x() + std::cos(local.yaw) * q.y() + local.y);
    }
    current->map.applyScan({local.x, local.y}, w);
    while (!worker.pushNode(nodeAt(i, local, t, current->id, current->origin))) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));  // a test may wait; fusion never does
    }
  }
  thread.request_stop();
  worker.wake();
  thread.join();
  const LoopClosureReport report = worker.report();
  EXPECT_GT(report.graph.loop_closures, 10U);
  // The room is 13.5 m x 8 m: the finished submaps cover it.
  EXPECT_GT(report.extent.max_x - report.extent.min_x, 13.0);
  EXPECT_GT(report.extent.max_y - report.extent.min_y, 7.5);
  EXPECT_LT(report.extent.max_x - report.extent.min_x, 20.0);
  // The correction maps the drifted frame back: global = correction * local.
  const Pose2D c = report.correction;
  const Pose2D undone = slam::compose(c, slam::compose(drift, truth.back()));
  EXPECT_NEAR(undone.x, truth.back().x, 0.05);
  EXPECT_NEAR(undone.y, truth.back().y, 0.05);
  EXPECT_NEAR(normalizeAngle(undone.yaw - truth.back().yaw), 0.0, 0.01);
  // An observation from the first lap needs no correction, one from the
  // second the same as the latest node.
  const Pose2D early = worker.correctionOfNode(5);
  EXPECT_NEAR(std::hypot(early.x, early.y), 0.0, 0.05);
  const Pose2D late = worker.correctionOfNode(static_cast<int>(worker.nodeCount()) - 1);
  EXPECT_NEAR(late.x, c.x, 0.05);
  std::vector<Pose2D> optimized;
  for (std::size_t i = 0; i < worker.nodeCount(); ++i) optimized.push_back(worker.optimizedPose(static_cast<int>(i)));
  EXPECT_LT(slam::absoluteTrajectoryError(optimized, truth).rmse_m, 0.03);
  // Every node's optimised pose is published for the world model, by node id.
  EXPECT_GE(worker.optimizedNodesVersion(), 1U);
  const auto published = worker.optimizedNodes();
  ASSERT_EQ(published->poses.size(), optimized.size());
  for (std::size_t i = 0; i < optimized.size(); ++i) {
    EXPECT_EQ(published->poses[i].x, optimized[i].x) << i;
    EXPECT_EQ(published->poses[i].yaw, optimized[i].yaw) << i;
  }
  const slam::LogOddsGrid map = worker.rebuildMap(fe.grid, {});
  EXPECT_GT(map.knownCells(), 5000U);
}

}  // namespace
}  // namespace usard::daemon
