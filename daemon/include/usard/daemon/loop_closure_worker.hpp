#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <stop_token>
#include <utility>

#include "usard/core/pose.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/pose_graph.hpp"
#include "usard/core/spsc_ring.hpp"
#include "usard/daemon/owner_pause.hpp"
#include "usard/daemon/shared_snapshots.hpp"
#include "usard/daemon/snapshot.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/messages.hpp"

namespace usard::daemon {

/// One scan for the pose graph, fixed-size so that the fusion thread hands
/// it over without allocating.
struct LoopClosureNode {
  double time_s{0.0};
  Pose2D local_pose;
  std::array<std::pair<int, Pose2D>, 2> into{};
  std::uint32_t into_count{0};
  std::uint32_t point_count{0};
  std::array<float, hal::LaserScan::kMaxBeams> x{};
  std::array<float, hal::LaserScan::kMaxBeams> y{};
};

/// Fills `node` from a front-end result that inserted the scan: its pose,
/// the submaps it went into and the one it was matched against, and its
/// endpoints (robot frame). Real-time: no allocation.
void fillLoopClosureNode(LoopClosureNode& node, const slam::FrontEndResult& r,
                         std::span<const Eigen::Vector2d> points_robot, double time_s) noexcept;

/// What the loop-closure thread hands back to the fusion thread: the
/// transform from the front end's drifting frame to the optimised map frame
/// (global = correction * local).
struct LoopClosureCorrection {
  Pose2D correction;
  std::uint64_t optimization{0};
};

/// Every node's pose in the optimised map frame after one optimisation, by
/// node id (the order the nodes were pushed in). The world model moves its
/// objects with the nodes they were seen from.
struct OptimizedNodes {
  std::uint64_t optimization{0};  ///< 0: none yet
  std::vector<Pose2D> poses;
};

/// For the status report.
struct LoopClosureReport {
  slam::PoseGraphStatistics graph{};
  slam::PoseGraph::Extent extent{};
  Pose2D correction;
  std::uint64_t nodes_received{0};
  bool busy{false};
};

/// Cartographer's global SLAM in its own thread: the fusion thread pushes
/// finished submaps and scan nodes; this thread searches loop closures,
/// optimises every few nodes, and publishes the correction. It may allocate
/// and take its time; the fusion thread never waits for it.
///
/// Overflow policy: both queues reject the newest item when full and count
/// it (reported as queue overflows). A dropped node only loses its
/// constraints; a dropped submap is never searched for closures.
class LoopClosureWorker {
 public:
  struct Options {
    slam::PoseGraphOptions graph{};
    int optimize_every_n_nodes{30};
    std::size_t node_queue_capacity{32};
    std::size_t submap_queue_capacity{8};
  };
  explicit LoopClosureWorker(const Options& options);

  // Fusion thread (producer), real-time: never blocks or allocates.
  bool pushNode(const LoopClosureNode& node) noexcept;
  bool pushSubmap(std::shared_ptr<const slam::Submap> submap) noexcept;
  /// Nodes the thread has fully processed (added, searched, and optimised
  /// when due). A simulation waits for it to keep runs deterministic.
  [[nodiscard]] std::uint64_t nodesProcessed() const noexcept {
    return processed_.load(std::memory_order_acquire);  // pairs with the release in drainOnce
  }
  /// The newest correction since the last call, if any.
  [[nodiscard]] std::optional<LoopClosureCorrection> takeCorrection() noexcept;
  /// Any thread, lock-free: the node poses of the latest optimisation, read
  /// in place while the lease is held (the fusion thread re-anchors the
  /// world model with them). Their version counts optimisations published.
  [[nodiscard]] SharedSnapshots<OptimizedNodes>::Lease optimizedNodes() const { return optimized_nodes_.read(); }
  [[nodiscard]] std::uint64_t optimizedNodesVersion() const noexcept { return optimized_nodes_.version(); }
  /// Where the fusion thread builds the next node in place.
  [[nodiscard]] LoopClosureNode& scratchNode() noexcept { return scratch_; }

  /// Thread body: runs until stopped, then drains what is queued and
  /// optimises once more.
  void run(const std::stop_token& stop) noexcept;

  /// Any thread.
  [[nodiscard]] LoopClosureReport report() const;
  [[nodiscard]] RingStats nodeQueueStats() const noexcept { return nodes_.stats(); }
  [[nodiscard]] RingStats submapQueueStats() const noexcept { return submaps_.stats(); }

  /// Before the thread starts: what was mapped before a restart. The maps
  /// built below start from it, so that they hold the whole mission.
  void setPriorMap(std::shared_ptr<const slam::LogOddsGrid> prior) noexcept { prior_map_ = std::move(prior); }

  /// Only once the thread has stopped: the map rebuilt from every node at
  /// its optimised pose, and the optimised poses with their times.
  [[nodiscard]] slam::LogOddsGrid rebuildMap(const slam::LogOddsGridOptions& grid, const Pose2D& laser_in_robot) const;
  /// Any thread: the same map, built while this thread is parked at the top
  /// of its loop (OwnerPause), or at once when it is not running. Nullopt
  /// while the graph has no node, or when the thread did not come round
  /// within `timeout`.
  [[nodiscard]] std::optional<slam::LogOddsGrid> buildMapNow(const slam::LogOddsGridOptions& grid,
                                                             const Pose2D& laser_in_robot,
                                                             std::chrono::milliseconds timeout);
  [[nodiscard]] std::size_t nodeCount() const noexcept { return graph_.nodeCount(); }
  [[nodiscard]] Pose2D optimizedPose(int node) const noexcept { return graph_.globalPose(node); }
  /// Only once the thread has stopped: the correction of a node, by id.
  [[nodiscard]] Pose2D correctionOfNode(int node) const noexcept { return graph_.correctionOfNode(node); }

  void wake() noexcept { bell_.ring(); }

 private:
  bool drainOnce();
  void optimizeAndPublish();

  Options options_;
  SpscFifo<LoopClosureNode> nodes_;
  SpscFifo<std::shared_ptr<const slam::Submap>> submaps_;
  SpscLatestRing<LoopClosureCorrection> corrections_;
  hal::Doorbell bell_;
  LoopClosureNode scratch_{};
  slam::PoseGraph graph_;
  std::uint64_t nodes_received_{0};
  std::atomic<std::uint64_t> processed_{0};
  std::uint64_t optimizations_{0};
  int nodes_since_optimization_{0};
  std::vector<Eigen::Vector2d> points_;
  SnapshotMailbox<LoopClosureReport> report_;
  SharedSnapshots<OptimizedNodes> optimized_nodes_;
  OwnerPause graph_pause_;  ///< map builders (saves) park the thread
  std::shared_ptr<const slam::LogOddsGrid> prior_map_;
};

}  // namespace usard::daemon
