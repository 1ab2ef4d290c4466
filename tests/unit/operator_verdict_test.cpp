// The operator's verdicts on the way to the fusion thread and back
// (OperatorRequests), and the objects that move with their SLAM nodes when
// loop closure corrects the map (NodeAnchors with the world model).

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "usard/core/slam/front_end.hpp"
#include "usard/core/worldmodel/world_model.hpp"
#include "usard/daemon/node_anchors.hpp"
#include "usard/daemon/operator_requests.hpp"

namespace usard::daemon {
namespace {

using namespace std::chrono_literals;
using worldmodel::ObjectState;
using Result = worldmodel::WorldModel::VerdictResult;

TEST(OperatorRequests, TheFusionThreadAnswersEachVerdictItApplied) {
  OperatorRequests requests;
  hal::Doorbell bell;
  std::atomic<int> applied{0};
  std::jthread fusion([&](const std::stop_token& st) {
    while (!st.stop_requested()) {
      const std::uint32_t ticket = bell.ticket();
      const bool any = requests.serve([&](const VerdictRequest& r) {
        ++applied;
        VerdictReply reply;
        reply.result = r.object_id == 7 ? Result::kApplied : Result::kUnknownId;
        reply.state = r.verdict;
        return reply;
      });
      if (!any) bell.waitFor(ticket, 20ms);
    }
  });
  const auto ok = requests.request(7, ObjectState::kConfirmed, bell, 2s);
  ASSERT_TRUE(ok.reply.has_value());
  EXPECT_EQ(ok.reply->result, Result::kApplied);
  EXPECT_EQ(ok.reply->state, ObjectState::kConfirmed);
  const auto unknown = requests.request(8, ObjectState::kDiscarded, bell, 2s);
  ASSERT_TRUE(unknown.reply.has_value());
  EXPECT_EQ(unknown.reply->result, Result::kUnknownId);
  EXPECT_EQ(applied.load(), 2);
  EXPECT_EQ(requests.timedOut(), 0U);
}

TEST(OperatorRequests, AnAnswerThatComesTooLateIsNotTakenForTheNextOne) {
  OperatorRequests requests;
  hal::Doorbell bell;
  // Nobody serves: the first request times out.
  const auto late = requests.request(1, ObjectState::kConfirmed, bell, 20ms);
  EXPECT_FALSE(late.reply.has_value());
  EXPECT_EQ(late.failure, OperatorRequests::Failure::kTimedOut);
  EXPECT_EQ(requests.timedOut(), 1U);
  // Then the fusion thread comes round: it applies the first (it was
  // handed over) and answers it, then the second.
  std::vector<std::uint32_t> seen;
  std::jthread fusion([&](const std::stop_token& st) {
    while (!st.stop_requested()) {
      (void)requests.serve([&](const VerdictRequest& r) {
        seen.push_back(r.object_id);
        VerdictReply reply;
        reply.result = Result::kApplied;
        reply.state = r.object_id == 2 ? ObjectState::kDiscarded : ObjectState::kConfirmed;
        return reply;
      });
      std::this_thread::sleep_for(1ms);
    }
  });
  const auto second = requests.request(2, ObjectState::kDiscarded, bell, 2s);
  ASSERT_TRUE(second.reply.has_value());
  EXPECT_EQ(second.reply->state, ObjectState::kDiscarded) << "its own answer, not the first request's";
  fusion.request_stop();
  fusion.join();
  EXPECT_EQ(seen, (std::vector<std::uint32_t>{1, 2}));
}

TEST(OperatorRequests, AFullQueueRefusesAtOnceAndChangesNothing) {
  OperatorRequests requests;
  hal::Doorbell bell;
  for (std::size_t i = 0; i < OperatorRequests::kCapacity; ++i) {
    EXPECT_EQ(requests.request(1, ObjectState::kConfirmed, bell, 1ms).failure, OperatorRequests::Failure::kTimedOut);
  }
  const auto refused = requests.request(1, ObjectState::kConfirmed, bell, 1s);
  EXPECT_FALSE(refused.reply.has_value());
  EXPECT_EQ(refused.failure, OperatorRequests::Failure::kBusy);
  EXPECT_EQ(requests.refused(), 1U);
}

worldmodel::Hypothesis victimAhead(double d) {
  worldmodel::Hypothesis h;
  h.z = {d, 0.0, 0.0};
  h.covariance = Eigen::Vector3d(0.05, 0.001, 0.001).asDiagonal();
  h.distance_source = worldmodel::DistanceSource::kLaser;
  h.score = 0.6;
  return h;
}

/// One object seen `d` m straight ahead of a robot at `robot`, anchored to `anchor`.
void seeFrom(worldmodel::WorldModel& model, const Pose2D& robot, const FrameAnchor& anchor, double d, double t) {
  std::vector<worldmodel::Hypothesis> hyps{victimAhead(d)};
  std::vector<worldmodel::HypothesisResult> results(1);
  worldmodel::Frame f;
  f.time_s = t;
  f.robot.pose = robot;
  f.robot.covariance = Eigen::Matrix3d::Identity() * 1e-4;
  f.hypotheses = hyps;
  f.anchor_node = anchor.node;
  f.anchor_pose = anchor.pose;
  model.update(f, nullptr, results);
  ASSERT_EQ(results[0].outcome, worldmodel::HypothesisOutcome::kCreated);
}

TEST(NodeAnchors, ALoopClosureCorrectionMovesEachObjectWithTheNodeItWasSeenFrom) {
  worldmodel::WorldModel model({});
  NodeAnchors anchors;
  const Pose2D no_correction{};
  // Nodes 0..9 along x, one per metre; an object seen 2 m ahead from node 3
  // and one from node 8 (the front end's frame is the map frame so far).
  std::vector<Pose2D> local;
  for (int i = 0; i < 10; ++i) {
    local.push_back({static_cast<double>(i), 0.0, 0.0});
    anchors.nodePushed(local.back(), no_correction);
    if (i == 3) seeFrom(model, local.back(), anchors.current(), 2.0, i);
    if (i == 8) seeFrom(model, local.back(), anchors.current(), 2.0, i);
  }
  EXPECT_EQ(anchors.current().node, 9);
  ASSERT_EQ(model.objects().size(), 2U);
  const Eigen::Vector3d before_3 = model.objects()[0].position;
  const Eigen::Vector3d before_8 = model.objects()[1].position;
  // An optimisation of nodes 0..5: node 3 moves by (0.3, -0.4) and turns
  // 0.1 rad; the newer nodes move with the new correction.
  std::vector<Pose2D> optimized(local.begin(), local.begin() + 6);
  optimized[3] = {3.3, -0.4, 0.1};
  const Pose2D correction{0.5, 0.2, -0.05};
  model.reanchor([&](std::int64_t id) { return anchors.poseAfter(id, optimized, correction); });
  anchors.corrected(optimized, correction);
  // Node 3's object: 2 m ahead of its node's new pose.
  const Eigen::Vector3d p3 = model.objects()[0].position;
  EXPECT_NEAR(p3.x(), 3.3 + 2.0 * std::cos(0.1), 1e-6);
  EXPECT_NEAR(p3.y(), -0.4 + 2.0 * std::sin(0.1), 1e-6);
  EXPECT_NEAR(p3.z(), before_3.z(), 1e-9);
  // Node 8's object: moved by the correction, as the robot's pose is.
  const Pose2D moved_8 = slam::compose(correction, {before_8.x(), before_8.y(), 0.0});
  const Eigen::Vector3d p8 = model.objects()[1].position;
  EXPECT_NEAR(p8.x(), moved_8.x, 1e-6);
  EXPECT_NEAR(p8.y(), moved_8.y, 1e-6);
  // The anchor for the next frames is node 9 at its corrected pose.
  const Pose2D node9 = slam::compose(correction, local[9]);
  EXPECT_NEAR(anchors.current().pose.x, node9.x, 1e-9);
  EXPECT_NEAR(anchors.current().pose.yaw, node9.yaw, 1e-9);
}

TEST(NodeAnchors, ANodeTooOldToRememberAndNotOptimisedKeepsItsObjectsWhereTheyAre) {
  NodeAnchors anchors;
  for (std::size_t i = 0; i < NodeAnchors::kRecentNodes + 10; ++i) {
    anchors.nodePushed({static_cast<double>(i), 0.0, 0.0}, {});
  }
  const std::vector<Pose2D> optimized(3, Pose2D{});
  const Pose2D correction{1.0, 0.0, 0.0};
  EXPECT_TRUE(anchors.poseAfter(2, optimized, correction).has_value()) << "optimised";
  EXPECT_FALSE(anchors.poseAfter(5, optimized, correction).has_value()) << "forgotten";
  const auto newest = anchors.poseAfter(NodeAnchors::kRecentNodes + 9, optimized, correction);
  ASSERT_TRUE(newest.has_value());
  EXPECT_NEAR(newest->x, NodeAnchors::kRecentNodes + 10.0, 1e-9);
  EXPECT_FALSE(anchors.poseAfter(NodeAnchors::kRecentNodes + 10, optimized, correction).has_value())
      << "not yet pushed";
  EXPECT_FALSE(anchors.poseAfter(-1, optimized, correction).has_value());
}

}  // namespace
}  // namespace usard::daemon
