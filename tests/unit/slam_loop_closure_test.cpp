// Loop closure: a drifting trajectory around a room, its scans in submaps
// built at the drifted poses; the pose graph finds the loop and removes the
// drift.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "slam_test_world.hpp"
#include "usard/core/slam/pose_graph.hpp"
#include "usard/core/slam/trajectory_metrics.hpp"

namespace usard::slam {
namespace {

using testing::roomWorld;
using testing::scanFrom;

constexpr int kSubmapNodes = 10;

struct DriftingRun {
  std::vector<Pose2D> truth;
  std::vector<Pose2D> drifted;
};

/// An ellipse around the room's centre, 80 poses a little past one lap. The
/// front end keeps each submap self-consistent, so the drift is a rigid
/// error per submap that grows from one submap to the next: 2 degrees and
/// 4 cm each, 14 degrees by the end.
DriftingRun loopWithDrift() {
  DriftingRun run;
  const int n = 80;
  Pose2D drift{};
  for (int i = 0; i < n; ++i) {
    const double a = 2.2 * std::numbers::pi * i / (n - 1);
    run.truth.push_back({2.5 * std::cos(a) - 0.5, 2.0 * std::sin(a), normalizeAngle(a + std::numbers::pi / 2)});
    if (i > 0 && i % kSubmapNodes == 0) drift = compose(drift, {0.08, -0.04, 3.0 * std::numbers::pi / 180});
    run.drifted.push_back(compose(drift, run.truth.back()));
  }
  return run;
}

/// Feeds the run to the graph as the front end would: submaps of
/// kSubmapNodes scans built at the drifted poses, each scan a node.
void feedRun(const DriftingRun& run, PoseGraph& graph) {
  const auto world = roomWorld();
  const FrontEndOptions fe_options;  // for the submaps' grid options
  std::shared_ptr<Submap> current;
  for (std::size_t i = 0; i < run.truth.size(); ++i) {
    if (i % kSubmapNodes == 0) {
      if (current) {
        current->finished = true;
        graph.addFinishedSubmap(current);
      }
      current = std::make_shared<Submap>(
          Submap{static_cast<int>(i / kSubmapNodes), run.drifted[i], MultiResolutionMap(fe_options.grid, 3), 0, false});
    }
    const auto points = scanFrom(world, run.truth[i]);
    const Pose2D& p = run.drifted[i];
    std::vector<Eigen::Vector2d> w;
    for (const auto& q : points) {
      w.emplace_back(std::cos(p.yaw) * q.x() - std::sin(p.yaw) * q.y() + p.x,
                     std::sin(p.yaw) * q.x() + std::cos(p.yaw) * q.y() + p.y);
    }
    current->map.applyScan({p.x, p.y}, w);
    ++current->scans;
    const std::pair<int, Pose2D> into{current->id, current->origin};
    (void)graph.addNode(static_cast<double>(i), p, points, {&into, 1});
  }
}

TEST(LoopClosure, RemovesTheDriftOfALoop) {
  const DriftingRun run = loopWithDrift();
  PoseGraphOptions options;
  options.loop_node_stride = 2;
  PoseGraph graph(options);
  feedRun(run, graph);
  graph.optimize();
  const auto& stats = graph.statistics();
  EXPECT_GT(stats.loop_closures, 5U);
  std::vector<Pose2D> optimized;
  for (std::size_t i = 0; i < graph.nodeCount(); ++i) optimized.push_back(graph.globalPose(static_cast<int>(i)));
  const double before = absoluteTrajectoryError(run.drifted, run.truth).rmse_m;
  const double after = absoluteTrajectoryError(optimized, run.truth).rmse_m;
  EXPECT_GT(before, 0.2) << "the test needs real drift";
  EXPECT_LT(after, 0.05) << "drift " << before << " m";
  // Nine in ten loop closures agree with the truth to 3 cm and 0.6 degrees.
  // The rest are real ambiguities of this symmetric room, not search errors:
  // a scan from one side matched into a submap seen from the other, where
  // the right pose scores lower than a shifted one (checked by hand, the
  // branch-and-bound result equals brute force). The Huber loss keeps them
  // from bending the graph.
  std::size_t loops = 0, agreeing = 0;
  for (const auto& c : graph.constraints()) {
    if (!c.loop) continue;
    ++loops;
    const Pose2D truth =
        between(run.truth[static_cast<std::size_t>(c.submap_first_node)], run.truth[static_cast<std::size_t>(c.node)]);
    if (std::hypot(c.relative.x - truth.x, c.relative.y - truth.y) < 0.03 &&
        std::fabs(normalizeAngle(c.relative.yaw - truth.yaw)) < 0.01) {
      ++agreeing;
    }
  }
  EXPECT_GE(agreeing * 10, loops * 9) << agreeing << " of " << loops << " loop closures agree with the truth";
}

TEST(LoopClosure, WrongClosuresAreSetAsideAndTheMapStaysRight) {
  const DriftingRun run = loopWithDrift();
  PoseGraphOptions options;
  options.loop_node_stride = 2;
  PoseGraph graph(options);
  feedRun(run, graph);
  // Three closures that a corridor-like ambiguity could produce: right
  // rotation, translation 1.5 m off.
  const std::vector<std::pair<int, int>> wrong{{0, 45}, {1, 63}, {2, 71}};
  for (const auto& [submap, node] : wrong) {
    const Pose2D truth =
        between(run.truth[static_cast<std::size_t>(submap * kSubmapNodes)], run.truth[static_cast<std::size_t>(node)]);
    graph.addLoopClosure(submap, node, {truth.x + 1.5, truth.y - 0.4, truth.yaw});
  }
  graph.optimize();
  EXPECT_GE(graph.statistics().rejected_closures, wrong.size());
  std::size_t wrong_active = 0;
  for (const auto& c : graph.constraints()) {
    for (const auto& [submap, node] : wrong) {
      if (c.loop && c.node == node && c.submap_first_node == submap * kSubmapNodes &&
          std::fabs(c.relative.x - between(run.truth[static_cast<std::size_t>(c.submap_first_node)],
                                           run.truth[static_cast<std::size_t>(node)])
                                       .x) > 1.0 &&
          c.active) {
        ++wrong_active;
      }
    }
  }
  EXPECT_EQ(wrong_active, 0U) << "every injected wrong closure is set aside";
  std::vector<Pose2D> optimized;
  for (std::size_t i = 0; i < graph.nodeCount(); ++i) optimized.push_back(graph.globalPose(static_cast<int>(i)));
  EXPECT_LT(absoluteTrajectoryError(optimized, run.truth).rmse_m, 0.05);
}

/// The ATE after optimising the drifting loop with wrong closures added
/// (right rotation, translation 1.5 m off), and the weight the optimisation
/// left on them.
double ateWithWrongClosures(const PoseGraphOptions& options) {
  const DriftingRun run = loopWithDrift();
  PoseGraph graph(options);
  feedRun(run, graph);
  for (const auto& [submap, node] :
       std::vector<std::pair<int, int>>{{0, 45}, {1, 63}, {2, 71}, {3, 77}, {0, 52}, {1, 57}, {2, 66}, {4, 75}}) {
    const Pose2D truth =
        between(run.truth[static_cast<std::size_t>(submap * kSubmapNodes)], run.truth[static_cast<std::size_t>(node)]);
    graph.addLoopClosure(submap, node, {truth.x + 1.5, truth.y - 0.4, truth.yaw});
  }
  graph.optimize();
  std::vector<Pose2D> optimized;
  for (std::size_t i = 0; i < graph.nodeCount(); ++i) optimized.push_back(graph.globalPose(static_cast<int>(i)));
  return absoluteTrajectoryError(optimized, run.truth).rmse_m;
}

// Without any set-aside round, dynamic covariance scaling alone fades the
// wrong closures out; Huber alone keeps pulling with a constant force
// (here 4 cm of bend against DCS's 3 mm).
TEST(LoopClosure, DynamicCovarianceScalingAloneKeepsWrongClosuresFromBendingTheMap) {
  PoseGraphOptions options;
  options.loop_node_stride = 2;
  options.loop_reject_sigmas = 0.0;
  options.loop_kernel = PoseGraphOptions::LoopKernel::kHuber;
  const double huber = ateWithWrongClosures(options);
  options.loop_kernel = PoseGraphOptions::LoopKernel::kDcs;
  const double dcs = ateWithWrongClosures(options);
  options.loop_kernel = PoseGraphOptions::LoopKernel::kHuberThenDcs;
  const double huber_then_dcs = ateWithWrongClosures(options);
  std::printf("ATE with 8 wrong closures, no set-aside: Huber %.3f m, DCS %.3f m, Huber then DCS %.3f m\n", huber, dcs,
              huber_then_dcs);
  EXPECT_LT(dcs, 0.01) << "Huber alone: " << huber << " m";
  EXPECT_LT(huber_then_dcs, 0.01);
  EXPECT_GT(huber, 5.0 * dcs) << "the wrong closures bend a Huber graph";
}

TEST(LoopClosure, ASearchPyramidCacheOfOneFindsTheSameClosuresAsOneThatHoldsThemAll) {
  const DriftingRun run = loopWithDrift();
  PoseGraphOptions options;
  options.loop_node_stride = 2;
  options.matcher_cache_size = 1;  // every search in another submap rebuilds
  PoseGraph small(options);
  feedRun(run, small);
  options.matcher_cache_size = 64;
  PoseGraph large(options);
  feedRun(run, large);
  EXPECT_GT(small.statistics().matcher_builds, large.statistics().matcher_builds);
  EXPECT_LE(large.statistics().matcher_builds, large.statistics().submaps) << "each finished submap built once at most";
  EXPECT_LT(small.statistics().matcher_bytes, large.statistics().matcher_bytes);
  const auto a = small.constraints();
  const auto b = large.constraints();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].node, b[i].node);
    EXPECT_EQ(a[i].submap_first_node, b[i].submap_first_node);
    EXPECT_EQ(a[i].relative.x, b[i].relative.x);
    EXPECT_EQ(a[i].relative.yaw, b[i].relative.yaw);
  }
  EXPECT_GT(large.memoryBytes(), large.statistics().submap_bytes);
}

TEST(LoopClosure, EachRejectedClosureIsReportedWithItsReason) {
  const DriftingRun run = loopWithDrift();
  PoseGraphOptions options;
  options.loop_node_stride = 2;
  options.max_ambiguity_ratio = 0.97;
  PoseGraph graph(options);
  feedRun(run, graph);
  const Pose2D truth = between(run.truth[0], run.truth[45]);
  graph.addLoopClosure(0, 45, {truth.x + 1.5, truth.y - 0.4, truth.yaw});
  graph.optimize();
  const auto& stats = graph.statistics();
  const auto rejected = graph.rejectedClosures();
  std::size_t ambiguous = 0, poor = 0, inconsistent = 0;
  bool injected_reported = false;
  for (const RejectedClosure& r : rejected) {
    EXPECT_GE(r.node, 0);
    EXPECT_LT(static_cast<std::size_t>(r.node), graph.nodeCount());
    EXPECT_EQ(r.submap_first_node, r.submap * kSubmapNodes);
    switch (r.reason) {
      case ClosureRejection::kAmbiguous:
        ++ambiguous;
        EXPECT_GE(r.runner_up, 0.97 * r.score);
        break;
      case ClosureRejection::kPoorRefinement:
        ++poor;
        EXPECT_LT(r.score, options.min_loop_score);
        break;
      case ClosureRejection::kInconsistent:
        ++inconsistent;
        EXPECT_GT(r.residual_sigmas, options.loop_reject_sigmas);
        injected_reported = injected_reported || (r.node == 45 && r.submap == 0);
        break;
    }
  }
  EXPECT_EQ(ambiguous, stats.ambiguous_closures);
  EXPECT_EQ(poor, stats.poor_closures);
  EXPECT_EQ(inconsistent, stats.rejected_closures);
  EXPECT_TRUE(injected_reported) << "the injected wrong closure is listed as inconsistent";
  EXPECT_STREQ(toString(ClosureRejection::kInconsistent), "inconsistent");
}

}  // namespace
}  // namespace usard::slam
