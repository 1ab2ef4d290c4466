#include "usard/core/slam/pose_graph.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace usard::slam {
namespace {

Pose2D toPose(const std::array<double, 3>& a) {
  return {a[0], a[1], a[2]};
}
std::array<double, 3> toArray(const Pose2D& p) {
  return {p.x, p.y, p.yaw};
}

/// r = W (between(submap, node) - z), W the inverse square-root covariance.
class RelativePoseCost {
 public:
  RelativePoseCost(const Pose2D& z, double sigma_xy, double sigma_yaw)
      : z_(z), inv_xy_(1.0 / sigma_xy), inv_yaw_(1.0 / sigma_yaw) {}

  template <typename T>
  bool operator()(const T* submap, const T* node, T* residual) const {
    using std::atan2;
    using std::cos;
    using std::sin;
    const T c = cos(submap[2]);
    const T s = sin(submap[2]);
    const T dx = node[0] - submap[0];
    const T dy = node[1] - submap[1];
    const T rx = c * dx + s * dy;
    const T ry = -s * dx + c * dy;
    const T dyaw = node[2] - submap[2] - T(z_.yaw);
    residual[0] = (rx - T(z_.x)) * T(inv_xy_);
    residual[1] = (ry - T(z_.y)) * T(inv_xy_);
    residual[2] = atan2(sin(dyaw), cos(dyaw)) * T(inv_yaw_);
    return true;
  }

 private:
  Pose2D z_;
  double inv_xy_;
  double inv_yaw_;
};

}  // namespace

PoseGraph::PoseGraph(const PoseGraphOptions& options) : options_(options) {}
PoseGraph::~PoseGraph() = default;

PoseGraph::SubmapState& PoseGraph::submapState(int id, const Pose2D& origin_local) {
  auto it = submaps_.find(id);
  if (it != submaps_.end()) return it->second;
  SubmapState state;
  state.origin_local = origin_local;
  state.first_node = static_cast<int>(nodes_.size());
  state.global = toArray(localToGlobal(origin_local));
  latest_submap_ = std::max(latest_submap_, id);
  ++stats_.submaps;
  return submaps_.emplace(id, std::move(state)).first->second;
}

Pose2D PoseGraph::localToGlobal(const Pose2D& local) const noexcept {
  const auto it = submaps_.find(latest_submap_);
  if (it == submaps_.end()) return local;
  // global = G_s * (O_s^-1 * local)
  return compose(toPose(it->second.global), between(it->second.origin_local, local));
}

Pose2D PoseGraph::correctionOfNode(int node) const noexcept {
  if (node < 0 || static_cast<std::size_t>(node) >= nodes_.size()) return {};
  const Node& n = nodes_[static_cast<std::size_t>(node)];
  // correction = global * local^-1
  return compose(toPose(n.global), between(n.local, Pose2D{}));
}

Pose2D PoseGraph::globalPose(int node) const noexcept {
  return toPose(nodes_[static_cast<std::size_t>(node)].global);
}
double PoseGraph::nodeTime(int node) const noexcept {
  return nodes_[static_cast<std::size_t>(node)].time_s;
}
std::span<const Eigen::Vector2d> PoseGraph::nodePoints(int node) const noexcept {
  return nodes_[static_cast<std::size_t>(node)].points;
}

int PoseGraph::addNode(double time_s, const Pose2D& local_pose, std::span<const Eigen::Vector2d> points_robot,
                       std::span<const std::pair<int, Pose2D>> into) {
  for (const auto& [id, origin] : into) (void)submapState(id, origin);
  Node node{time_s,
            local_pose,
            toArray(localToGlobal(local_pose)),
            std::vector<Eigen::Vector2d>(points_robot.begin(), points_robot.end()),
            {}};
  const int index = static_cast<int>(nodes_.size());
  for (const auto& [id, origin] : into) {
    node.submaps.push_back(id);
    constraints_.push_back({id, index, between(origin, local_pose), false});
    ++stats_.intra_constraints;
  }
  nodes_.push_back(std::move(node));
  ++stats_.nodes;
  if (options_.loop_node_stride > 0 && index % options_.loop_node_stride == 0) searchLoopClosures(index);
  return index;
}

void PoseGraph::addFinishedSubmap(std::shared_ptr<const Submap> submap) {
  SubmapState& state = submapState(submap->id, submap->origin);
  if (state.finished()) return;
  // Refinement matches on the two finest levels (see searchLoopClosures);
  // the search's pyramid is built from the finest when a search needs it.
  const int kept = std::min(2, submap->map.levels());
  state.frozen.reserve(static_cast<std::size_t>(kept));
  for (int k = 0; k < kept; ++k) {
    state.frozen.emplace_back(submap->map.level(k));
    stats_.submap_bytes += state.frozen.back().memoryBytes();
  }
}

const BranchAndBoundMatcher& PoseGraph::matcherFor(int id, const SubmapState& state) {
  ++matcher_uses_;
  for (CachedMatcher& m : matchers_) {
    if (m.submap == id) {
      m.last_use = matcher_uses_;
      return *m.matcher;
    }
  }
  // Not cached: rebuild the least recently used pyramid in place (its
  // storage grows only when this submap is larger), or add one.
  CachedMatcher* slot = nullptr;
  if (matchers_.size() < static_cast<std::size_t>(std::max(1, options_.matcher_cache_size))) {
    slot = &matchers_.emplace_back();
  } else {
    slot = &*std::min_element(matchers_.begin(), matchers_.end(),
                              [](const CachedMatcher& a, const CachedMatcher& b) { return a.last_use < b.last_use; });
  }
  const CompactGrid& grid = state.frozen.front();
  if (slot->matcher) {
    stats_.matcher_bytes -= slot->matcher->memoryBytes();
    slot->matcher->rebuild(grid, grid.bounds(), scratch_);
  } else {
    slot->matcher = std::make_unique<BranchAndBoundMatcher>(grid, options_.search);
  }
  stats_.matcher_bytes += slot->matcher->memoryBytes();
  ++stats_.matcher_builds;
  slot->submap = id;
  slot->last_use = matcher_uses_;
  return *slot->matcher;
}

void PoseGraph::recordRejection(const RejectedClosure& r) {
  if (search_rejections_.size() < kMaxRejectionRecords) {
    search_rejections_.push_back(r);
    return;
  }
  search_rejections_[search_rejections_next_] = r;
  search_rejections_next_ = (search_rejections_next_ + 1) % kMaxRejectionRecords;
}

std::vector<RejectedClosure> PoseGraph::rejectedClosures() const {
  std::vector<RejectedClosure> out;
  out.reserve(search_rejections_.size() + stats_.rejected_closures);
  // Oldest first: the ring's next slot holds the oldest once it is full.
  for (std::size_t i = 0; i < search_rejections_.size(); ++i) {
    out.push_back(search_rejections_[(search_rejections_next_ + i) % search_rejections_.size()]);
  }
  for (const Constraint& c : constraints_) {
    if (!c.loop || c.active) continue;
    out.push_back({c.node, c.submap, submaps_.at(c.submap).first_node, ClosureRejection::kInconsistent, c.score, 0.0,
                   residualSigmas(c)});
  }
  return out;
}

std::size_t PoseGraph::memoryBytes() const noexcept {
  std::size_t bytes = stats_.submap_bytes + stats_.matcher_bytes + scratch_.sharp.capacity() +
                      scratch_.row_max.capacity() + constraints_.capacity() * sizeof(Constraint);
  for (const Node& n : nodes_) bytes += sizeof(Node) + n.points.capacity() * sizeof(Eigen::Vector2d);
  return bytes;
}

const char* toString(ClosureRejection reason) noexcept {
  switch (reason) {
    case ClosureRejection::kAmbiguous: return "ambiguous";
    case ClosureRejection::kPoorRefinement: return "poor-refinement";
    case ClosureRejection::kInconsistent: return "inconsistent";
  }
  return "unknown";
}

void PoseGraph::searchLoopClosures(int index) {
  const Node& node = nodes_[static_cast<std::size_t>(index)];
  const Pose2D global = toPose(node.global);
  const auto start = std::chrono::steady_clock::now();
  // Candidates: finished submaps within reach that are not the node's own
  // nor its recent neighbours (those share nodes with it already), nearest
  // first, at most max_submaps_per_node of them.
  const int newest_own = node.submaps.empty() ? -1 : *std::max_element(node.submaps.begin(), node.submaps.end());
  candidates_.clear();
  for (auto& [id, state] : submaps_) {
    if (!state.finished() || id >= newest_own - options_.skip_recent_submaps) continue;
    if (std::find(node.submaps.begin(), node.submaps.end(), id) != node.submaps.end()) continue;
    const Pose2D relative = between(toPose(state.global), global);
    const double distance = std::hypot(relative.x, relative.y);
    if (distance > options_.max_constraint_distance_m) continue;
    candidates_.push_back({distance, id});
  }
  std::sort(candidates_.begin(), candidates_.end());
  if (options_.max_submaps_per_node > 0 &&
      candidates_.size() > static_cast<std::size_t>(options_.max_submaps_per_node)) {
    candidates_.resize(static_cast<std::size_t>(options_.max_submaps_per_node));
  }
  for (const auto& candidate : candidates_) {
    const int id = candidate.second;
    SubmapState& state = submaps_.at(id);
    // The node's pose in the submap's grid (the front end's local frame).
    const Pose2D relative = between(toPose(state.global), global);
    const Pose2D guess = compose(state.origin_local, relative);
    ++stats_.loop_searches;
    const auto found = matcherFor(id, state).match(node.points, guess);
    if (!found) continue;
    if (found->runner_up_score >= options_.max_ambiguity_ratio * found->score) {
      ++stats_.ambiguous_closures;
      recordRejection(
          {index, id, state.first_node, ClosureRejection::kAmbiguous, found->score, found->runner_up_score, 0.0});
      continue;
    }
    ScanMatcherOptions refine;
    refine.max_iterations = options_.refine_iterations;
    MatchResult m;
    m.pose = found->pose;
    for (auto level = state.frozen.rbegin(); level != state.frozen.rend(); ++level) {
      const MatchResult refined = matchScan(*level, node.points, m.pose, refine);
      if (refined.valid) m = refined;
    }
    if (!m.valid || m.score < options_.min_loop_score) {
      ++stats_.poor_closures;
      recordRejection(
          {index, id, state.first_node, ClosureRejection::kPoorRefinement, m.valid ? m.score : found->score, 0.0, 0.0});
      continue;
    }
    constraints_.push_back({id, index, between(state.origin_local, m.pose), true, true, m.score});
    ++stats_.loop_closures;
  }
  stats_.total_search_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void PoseGraph::addLoopClosure(int submap_id, int node, const Pose2D& node_in_submap) {
  if (submaps_.count(submap_id) == 0 || node < 0 || node >= static_cast<int>(nodes_.size())) return;
  constraints_.push_back({submap_id, node, node_in_submap, true});
  ++stats_.loop_closures;
}

PoseGraph::Extent PoseGraph::extent() const noexcept {
  Extent e;
  bool any = false;
  for (const auto& [id, state] : submaps_) {
    if (!state.finished() || state.frozen.front().empty()) continue;
    const CompactGrid& g = state.frozen.front();
    const CellBox b = g.bounds();
    // global = G_s * O_s^-1 * local
    const Pose2D to_global = compose(toPose(state.global), between(state.origin_local, Pose2D{}));
    const double r = g.resolution();
    for (const auto& [cx, cy] : {std::pair{b.min.x, b.min.y}, std::pair{b.max.x, b.min.y}, std::pair{b.min.x, b.max.y},
                                 std::pair{b.max.x, b.max.y}}) {
      const Pose2D corner = compose(to_global, {cx * r, cy * r, 0.0});
      if (!any) {
        e.min_x = e.max_x = corner.x;
        e.min_y = e.max_y = corner.y;
        any = true;
      }
      e.min_x = std::min(e.min_x, corner.x);
      e.max_x = std::max(e.max_x, corner.x);
      e.min_y = std::min(e.min_y, corner.y);
      e.max_y = std::max(e.max_y, corner.y);
    }
    e.known_m2 += static_cast<double>(g.knownCells()) * r * r;
  }
  return e;
}

LogOddsGrid PoseGraph::buildMap(const LogOddsGridOptions& grid, const Pose2D& laser_in_robot) const {
  LogOddsGrid map(grid);
  drawNodes(map, laser_in_robot);
  return map;
}

void PoseGraph::drawNodes(LogOddsGrid& map, const Pose2D& laser_in_robot) const {
  std::vector<Eigen::Vector2d> world;
  for (const Node& n : nodes_) {
    const Pose2D pose = toPose(n.global);
    const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
    world.clear();
    for (const auto& p : n.points) world.emplace_back(c * p.x() - s * p.y() + pose.x, s * p.x() + c * p.y() + pose.y);
    const Pose2D laser = compose(pose, laser_in_robot);
    map.applyScan({laser.x, laser.y}, world);
  }
}

std::vector<PoseGraph::ConstraintView> PoseGraph::constraints() const {
  std::vector<ConstraintView> out;
  out.reserve(constraints_.size());
  for (const Constraint& c : constraints_) {
    const SubmapState& s = submaps_.at(c.submap);
    // The submap's origin is its first node's local pose, so the relative
    // pose to that node is the constraint itself.
    out.push_back({s.first_node, c.node, c.relative, c.loop, c.active});
  }
  return out;
}

double PoseGraph::residualSigmas(const Constraint& c) const {
  const Pose2D relative =
      between(toPose(submaps_.at(c.submap).global), toPose(nodes_[static_cast<std::size_t>(c.node)].global));
  const double sxy = c.loop ? options_.loop_sigma_xy_m : options_.intra_sigma_xy_m;
  const double syaw = c.loop ? options_.loop_sigma_yaw_rad : options_.intra_sigma_yaw_rad;
  const double ex = (relative.x - c.relative.x) / sxy;
  const double ey = (relative.y - c.relative.y) / sxy;
  const double eyaw = normalizeAngle(relative.yaw - c.relative.yaw) / syaw;
  return std::sqrt(ex * ex + ey * ey + eyaw * eyaw);
}

namespace {

/// Dynamic covariance scaling as a loss on the squared residual s: the
/// residual scaled by min(1, 2 phi / (phi + s)) gives rho(s) = s up to phi
/// and 3 phi - 4 phi^2 / (phi + s) above, continuous to its first derivative.
class DynamicCovarianceScalingLoss final : public ceres::LossFunction {
 public:
  explicit DynamicCovarianceScalingLoss(double phi) : phi_(phi) {}
  void Evaluate(double s, double rho[3]) const override {
    if (s <= phi_) {
      rho[0] = s;
      rho[1] = 1.0;
      rho[2] = 0.0;
      return;
    }
    const double d = phi_ + s;
    rho[0] = 3.0 * phi_ - 4.0 * phi_ * phi_ / d;
    rho[1] = 4.0 * phi_ * phi_ / (d * d);
    rho[2] = -8.0 * phi_ * phi_ / (d * d * d);
  }

 private:
  double phi_;
};

}  // namespace

void PoseGraph::solve(PoseGraphOptions::LoopKernel kernel) {
  if (kernel == PoseGraphOptions::LoopKernel::kHuberThenDcs) {
    solve(PoseGraphOptions::LoopKernel::kHuber);
    kernel = PoseGraphOptions::LoopKernel::kDcs;
  }
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (const Constraint& c : constraints_) {
    if (!c.active) continue;
    const double sxy = c.loop ? options_.loop_sigma_xy_m : options_.intra_sigma_xy_m;
    const double syaw = c.loop ? options_.loop_sigma_yaw_rad : options_.intra_sigma_yaw_rad;
    auto* cost =
        new ceres::AutoDiffCostFunction<RelativePoseCost, 3, 3, 3>(new RelativePoseCost(c.relative, sxy, syaw));
    ceres::LossFunction* loss = nullptr;
    if (c.loop && kernel == PoseGraphOptions::LoopKernel::kDcs) {
      loss = new DynamicCovarianceScalingLoss(options_.dcs_phi);
    } else if (c.loop) {
      loss = new ceres::HuberLoss(options_.loop_huber_sigmas);
    } else if (options_.intra_huber_sigmas > 0.0) {
      loss = new ceres::HuberLoss(options_.intra_huber_sigmas);
    }
    problem.AddResidualBlock(cost, loss, submaps_.at(c.submap).global.data(),
                             nodes_[static_cast<std::size_t>(c.node)].global.data());
  }
  // The first submap anchors the map frame.
  problem.SetParameterBlockConstant(submaps_.begin()->second.global.data());
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = options_.max_solver_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  for (auto& [id, state] : submaps_) state.global[2] = normalizeAngle(state.global[2]);
  for (auto& n : nodes_) n.global[2] = normalizeAngle(n.global[2]);
}

void PoseGraph::optimize() {
  if (constraints_.empty()) return;
  const auto start = std::chrono::steady_clock::now();
  // Solve, set aside the loop closures the solution disagrees with most,
  // and solve again: a Huber loss bounds a wrong closure's pull but does not
  // remove it. Only the worst ones go each round, since a wrong closure also
  // drags the right ones' residuals up until it is gone.
  for (int round = 0;; ++round) {
    solve(options_.loop_kernel);
    if (round >= options_.max_rejection_rounds || options_.loop_reject_sigmas <= 0.0) break;
    double worst = 0.0;
    for (const Constraint& c : constraints_) {
      if (c.loop && c.active) worst = std::max(worst, residualSigmas(c));
    }
    if (worst <= options_.loop_reject_sigmas) break;
    const double cut = std::max(options_.loop_reject_sigmas, 0.5 * worst);
    for (Constraint& c : constraints_) {
      if (c.loop && c.active && residualSigmas(c) > cut) c.active = false;
    }
  }
  // Set-aside closures the final solution agrees with come back next time.
  stats_.rejected_closures = 0;
  for (Constraint& c : constraints_) {
    if (!c.loop) continue;
    if (!c.active && residualSigmas(c) <= options_.loop_reject_sigmas) c.active = true;
    if (!c.active) ++stats_.rejected_closures;
  }
  stats_.last_optimization_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  stats_.total_optimization_s += stats_.last_optimization_s;
  ++stats_.optimizations;
}

}  // namespace usard::slam
