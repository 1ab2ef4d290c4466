#pragma once

// Which SLAM node the world model anchors what it sees to, and where each
// node is after loop closure moved the map. The fusion thread numbers the
// nodes as the loop-closure worker receives them (the worker's node ids),
// remembers the front-end pose of the recent ones, and, when an
// optimisation comes back, gives every anchor node its new pose: the
// optimised pose for the nodes the optimisation saw, the new correction
// applied to the front-end pose for the newer ones (as the robot's pose
// moves), none for nodes too old to remember and not optimised.
//
// Real-time: fixed size, no allocation.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/daemon/world_model_feed.hpp"

namespace usard::daemon {

class NodeAnchors {
 public:
  static constexpr std::size_t kRecentNodes = 256;

  /// The worker took a node at `local_pose` (front-end frame) while the map
  /// frame was `correction` * front-end frame. It becomes the anchor.
  void nodePushed(const Pose2D& local_pose, const Pose2D& correction) noexcept;

  /// The anchor for a frame taken now: the newest node and its map pose.
  [[nodiscard]] FrameAnchor current() const noexcept { return current_; }
  [[nodiscard]] std::uint64_t pushed() const noexcept { return pushed_; }

  /// Node `id`'s pose in the map frame once the optimisation that gave
  /// `optimized` (poses by node id) and `correction` is applied.
  [[nodiscard]] std::optional<Pose2D> poseAfter(std::int64_t id, const std::vector<Pose2D>& optimized,
                                                const Pose2D& correction) const noexcept;

  /// The map moved: the current anchor's pose follows.
  void corrected(const std::vector<Pose2D>& optimized, const Pose2D& correction) noexcept;

 private:
  std::uint64_t pushed_{0};
  FrameAnchor current_{};
  std::array<Pose2D, kRecentNodes> recent_local_{};
};

}  // namespace usard::daemon
