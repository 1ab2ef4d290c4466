#include "usard/daemon/loop_closure_worker.hpp"

#include <algorithm>
#include <cerrno>
#include <system_error>

#include <spdlog/spdlog.h>

#include "usard/daemon/task_pool.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <chrono>
#include <cmath>

namespace usard::daemon {
namespace {
constexpr auto kLoopClosureIdleWait = std::chrono::milliseconds(50);
}  // namespace

void fillLoopClosureNode(LoopClosureNode& node, const slam::FrontEndResult& r,
                         std::span<const Eigen::Vector2d> points_robot, double time_s) noexcept {
  node.time_s = time_s;
  node.local_pose = r.pose.pose;
  node.into_count = 0;
  for (std::size_t i = 0; i < r.inserted_count && i < node.into.size(); ++i)
    node.into[node.into_count++] = r.inserted_into[i];
  if (r.matched_against.first >= 0 && node.into_count < node.into.size() &&
      std::none_of(node.into.begin(), node.into.begin() + node.into_count,
                   [&](const auto& s) { return s.first == r.matched_against.first; })) {
    node.into[node.into_count++] = r.matched_against;
  }
  const std::size_t n = std::min(points_robot.size(), node.x.size());
  for (std::size_t i = 0; i < n; ++i) {
    node.x[i] = static_cast<float>(points_robot[i].x());
    node.y[i] = static_cast<float>(points_robot[i].y());
  }
  node.point_count = static_cast<std::uint32_t>(n);
}

LoopClosureWorker::LoopClosureWorker(const Options& options)
    : options_(options),
      nodes_(options.node_queue_capacity),
      submaps_(options.submap_queue_capacity),
      corrections_(2),
      graph_(options.graph) {
  points_.reserve(hal::LaserScan::kMaxBeams);
}

bool LoopClosureWorker::pushNode(const LoopClosureNode& node) noexcept {
  const bool pushed = nodes_.tryPush(node);
  bell_.ring();
  return pushed;
}

bool LoopClosureWorker::pushSubmap(std::shared_ptr<const slam::Submap> submap) noexcept {
  const bool pushed = submaps_.tryPush(std::move(submap));
  bell_.ring();
  return pushed;
}

std::optional<LoopClosureCorrection> LoopClosureWorker::takeCorrection() noexcept {
  std::optional<LoopClosureCorrection> newest;
  LoopClosureCorrection c;
  while (corrections_.tryPop(c)) newest = c;
  return newest;
}

bool LoopClosureWorker::drainOnce() {
  bool any = false;
  // Submaps first: a node may be searched in a submap finished just before it.
  while (std::shared_ptr<const slam::Submap>* s = submaps_.front()) {
    graph_.addFinishedSubmap(std::move(*s));
    submaps_.pop();
    any = true;
  }
  if (LoopClosureNode* n = nodes_.front()) {
    points_.clear();
    for (std::uint32_t i = 0; i < n->point_count; ++i) points_.emplace_back(n->x[i], n->y[i]);
    (void)graph_.addNode(n->time_s, n->local_pose, points_, {n->into.data(), n->into_count});
    nodes_.pop();
    ++nodes_received_;
    ++nodes_since_optimization_;
    any = true;
  }
  return any;
}

void LoopClosureWorker::optimizeAndPublish() {
  graph_.optimize();
  nodes_since_optimization_ = 0;
  ++optimizations_;
  const LoopClosureCorrection c{graph_.localToGlobal(Pose2D{}), optimizations_};
  // The node poses before the correction: whoever sees the correction finds
  // poses at least as new. This thread may allocate (a draft's vector grows).
  if (OptimizedNodes* nodes = optimized_nodes_.draft()) {
    nodes->optimization = optimizations_;
    nodes->poses.resize(graph_.nodeCount());
    for (std::size_t i = 0; i < nodes->poses.size(); ++i) nodes->poses[i] = graph_.globalPose(static_cast<int>(i));
    (void)optimized_nodes_.publish();
  }
  (void)corrections_.push(c);
  LoopClosureReport r;
  r.graph = graph_.statistics();
  r.extent = graph_.extent();
  r.correction = c.correction;
  r.nodes_received = nodes_received_;
  (void)report_.tryPublish(r);
}

void LoopClosureWorker::run(const std::stop_token& stop) noexcept {
  // Not a real-time thread: the pose graph allocates and Ceres may take
  // tens of milliseconds. Nothing here throws on input. It yields the CPU
  // to the sensor and fusion threads (nice +10 for this thread only; Linux
  // threads have their own nice value).
  nameThisThread("usard-loopclose");
  if (!lowerThisThreadsPriority(10)) {
    spdlog::warn("loop closure: cannot lower the thread's priority: {}",
                 std::error_code(errno, std::generic_category()).message());
  }
  graph_pause_.setRunning(true);
  while (!stop.stop_requested()) {
    graph_pause_.safePoint();
    const std::uint32_t ticket = bell_.ticket();
    if (drainOnce()) {
      if (options_.optimize_every_n_nodes > 0 && nodes_since_optimization_ >= options_.optimize_every_n_nodes) {
        optimizeAndPublish();
      }
      // release: the graph's update and its correction are visible to
      // whoever sees the count.
      processed_.store(nodes_received_, std::memory_order_release);
      continue;
    }
    bell_.waitFor(ticket, kLoopClosureIdleWait);
  }
  while (drainOnce()) {
  }
  if (graph_.nodeCount() > 0) optimizeAndPublish();
  graph_pause_.setRunning(false);
}

std::optional<slam::LogOddsGrid> LoopClosureWorker::buildMapNow(const slam::LogOddsGridOptions& grid,
                                                                const Pose2D& laser_in_robot,
                                                                std::chrono::milliseconds timeout) {
  std::optional<slam::LogOddsGrid> map;
  (void)graph_pause_.whilePaused(
      [&] {
        if (prior_map_) {
          map.emplace(*prior_map_);
          graph_.drawNodes(*map, laser_in_robot);
        } else if (graph_.nodeCount() > 0) {
          map.emplace(graph_.buildMap(grid, laser_in_robot));
        }
      },
      timeout, &bell_);
  return map;
}

LoopClosureReport LoopClosureWorker::report() const {
  LoopClosureReport r;
  report_.read(r);
  return r;
}

slam::LogOddsGrid LoopClosureWorker::rebuildMap(const slam::LogOddsGridOptions& grid,
                                                const Pose2D& laser_in_robot) const {
  if (!prior_map_) return graph_.buildMap(grid, laser_in_robot);
  slam::LogOddsGrid map(*prior_map_);
  graph_.drawNodes(map, laser_in_robot);
  return map;
}

}  // namespace usard::daemon
