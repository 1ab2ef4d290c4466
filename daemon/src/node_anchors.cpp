#include "usard/daemon/node_anchors.hpp"

#include "usard/core/slam/front_end.hpp"

namespace usard::daemon {

void NodeAnchors::nodePushed(const Pose2D& local_pose, const Pose2D& correction) noexcept {
  current_.node = static_cast<std::int64_t>(pushed_);
  current_.pose = slam::compose(correction, local_pose);
  recent_local_[pushed_ % kRecentNodes] = local_pose;
  ++pushed_;
}

std::optional<Pose2D> NodeAnchors::poseAfter(std::int64_t id, const std::vector<Pose2D>& optimized,
                                             const Pose2D& correction) const noexcept {
  if (id < 0) return std::nullopt;
  const auto n = static_cast<std::uint64_t>(id);
  if (n < optimized.size()) return optimized[n];
  if (n < pushed_ && pushed_ - n <= kRecentNodes) return slam::compose(correction, recent_local_[n % kRecentNodes]);
  return std::nullopt;
}

void NodeAnchors::corrected(const std::vector<Pose2D>& optimized, const Pose2D& correction) noexcept {
  if (const auto p = poseAfter(current_.node, optimized, correction)) current_.pose = *p;
}

}  // namespace usard::daemon
