#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/compact_grid.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/scan_matcher.hpp"

namespace usard::slam {

struct PoseGraphOptions {
  /// Node-in-submap constraints from the front end.
  /// As loose as the loop closures: the front end's drift within a submap
  /// (p50 6 cm, 0.5 degrees on the Intel log) is what loop closure corrects.
  double intra_sigma_xy_m{0.05};
  double intra_sigma_yaw_rad{0.01};
  /// Loop-closure constraints, with a Huber loss (in sigmas) so that a wrong
  /// closure that slips through bends the graph less.
  double loop_sigma_xy_m{0.05};
  double loop_sigma_yaw_rad{0.01};
  double loop_huber_sigmas{2.0};
  /// The robust kernel on loop closures. Dynamic covariance scaling
  /// (Agarwal et al. 2013) scales a closure's information by
  /// min(1, 2 phi / (phi + chi^2)): a closure that disagrees with the rest
  /// fades out smoothly instead of pulling with a constant force as Huber's.
  /// kHuberThenDcs solves with Huber first and then with DCS from there:
  /// DCS alone, from a front end that drifted far, fades out the right
  /// closures with the wrong ones.
  enum class LoopKernel : std::uint8_t { kHuber, kDcs, kHuberThenDcs };
  LoopKernel loop_kernel{LoopKernel::kHuber};
  double dcs_phi{1.0};
  /// A Huber loss on the node-in-submap constraints too (0: none): where the
  /// front end mismatched a scan, consistent loop closures can outvote it.
  double intra_huber_sigmas{0.0};
  /// Finished submaps whose origin is within this of a node are searched.
  double max_constraint_distance_m{10.0};
  /// Submaps this close in sequence to the node's own are not searched (they
  /// overlap it and share its constraints); of the rest, the nearest
  /// max_submaps_per_node are (0: all).
  int skip_recent_submaps{1};
  int max_submaps_per_node{6};
  /// Every n-th node is matched against the finished submaps.
  int loop_node_stride{3};
  BranchAndBoundOptions search{.ambiguity_radius_m = 0.5};
  /// Score a refined loop-closure match needs (mean map probability).
  double min_loop_score{0.6};
  /// A closure is ambiguous, and dropped, when the search finds another pose
  /// farther than search.ambiguity_radius_m that scores at least this
  /// fraction of the winner (corridors, rows of identical offices).
  double max_ambiguity_ratio{0.9};
  /// After each optimisation, loop closures whose residual exceeds this many
  /// sigmas (the root of chi^2) are set aside and the graph is solved again;
  /// set-aside closures come back when a later solution agrees with them.
  double loop_reject_sigmas{4.0};
  int max_rejection_rounds{4};
  int refine_iterations{10};
  int max_solver_iterations{50};
  /// Search pyramids kept for the submaps searched most recently. A node is
  /// searched in the finished submaps around it, so consecutive nodes reuse
  /// them; the others are rebuilt from the submap's compact grid when needed.
  /// Bounds the pyramids' memory (7 bytes per cell each) by this count, not
  /// by the mission's length.
  int matcher_cache_size{12};
};

/// Why a loop-closure candidate did not become (or stay) a constraint.
enum class ClosureRejection : std::uint8_t {
  kAmbiguous,       ///< another pose far from the best scores nearly as well
  kPoorRefinement,  ///< the refined match scores below min_loop_score
  kInconsistent,    ///< set aside by the optimisation: the graph disagrees
};
[[nodiscard]] const char* toString(ClosureRejection reason) noexcept;

/// One rejected loop closure, for the operator and the evaluation tools.
struct RejectedClosure {
  int node{0};
  int submap{0};
  int submap_first_node{0};  ///< the node that started the submap
  ClosureRejection reason{ClosureRejection::kAmbiguous};
  double score{0.0};      ///< the search's (or refinement's) score
  double runner_up{0.0};  ///< kAmbiguous: the best pose far from the winner
  /// kInconsistent: the final solution's residual, in sigmas.
  double residual_sigmas{0.0};
};

struct PoseGraphStatistics {
  std::size_t nodes{0};
  std::size_t submaps{0};
  std::size_t intra_constraints{0};
  std::size_t loop_searches{0};
  std::size_t loop_closures{0};
  std::size_t ambiguous_closures{0};
  /// Loop closures currently set aside as inconsistent with the graph.
  std::size_t rejected_closures{0};
  /// Candidates dropped before they became constraints (refined too poorly).
  std::size_t poor_closures{0};
  /// The finished submaps' compact grids, and the search pyramids cached.
  std::size_t submap_bytes{0};
  std::size_t matcher_bytes{0};
  std::size_t matcher_builds{0};
  std::size_t optimizations{0};
  double last_optimization_s{0.0};
  double total_search_s{0.0};
  double total_optimization_s{0.0};
};

/// Cartographer-style sparse pose adjustment over submaps and scan nodes:
/// node-in-submap constraints from the front end, loop closures from a
/// branch-and-bound search of each node in finished submaps, optimised with
/// Ceres. Pure computation: the daemon runs it in its own thread.
class PoseGraph {
 public:
  explicit PoseGraph(const PoseGraphOptions& options);
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  /// A scan node at its front-end (local) pose, inserted into the submaps
  /// `into` (their ids, with the local pose each was started at). Returns
  /// the node index. Searches loop closures for this node if it is due.
  int addNode(double time_s, const Pose2D& local_pose, std::span<const Eigen::Vector2d> points_robot,
              std::span<const std::pair<int, Pose2D>> into);

  /// A submap the front end finished: from now on nodes are matched in it.
  /// The graph keeps a compact copy of its grids and drops the submap.
  void addFinishedSubmap(std::shared_ptr<const Submap> submap);

  /// A loop closure found elsewhere (an operator's or another search's):
  /// node `node` at `node_in_submap` in the frame of submap `submap_id`'s
  /// origin. It goes through the same consistency check as the graph's own.
  void addLoopClosure(int submap_id, int node, const Pose2D& node_in_submap);

  /// Optimises all poses (a few Ceres iterations).
  void optimize();

  [[nodiscard]] std::size_t nodeCount() const noexcept { return nodes_.size(); }
  [[nodiscard]] Pose2D globalPose(int node) const noexcept;
  [[nodiscard]] double nodeTime(int node) const noexcept;
  [[nodiscard]] std::span<const Eigen::Vector2d> nodePoints(int node) const noexcept;
  /// The correction (global = correction * local) of a node: what
  /// re-anchors an observation made from it. By node id, never by time: the
  /// times of a log need not be unique (see checkTimestamps). Identity for
  /// an id that is not a node.
  [[nodiscard]] Pose2D correctionOfNode(int node) const noexcept;
  /// The current local-to-global correction applied to a front-end pose.
  [[nodiscard]] Pose2D localToGlobal(const Pose2D& local) const noexcept;
  [[nodiscard]] const PoseGraphStatistics& statistics() const noexcept { return stats_; }
  /// The optimised map's extent: the finished submaps' grids placed at
  /// their optimised poses (axis-aligned bounds, metres). Empty (min > max)
  /// before the first submap is finished.
  struct Extent {
    double min_x{0.0}, min_y{0.0}, max_x{-1.0}, max_y{-1.0};
    double known_m2{0.0};  ///< known cells summed over submaps (they overlap)
  };
  [[nodiscard]] Extent extent() const noexcept;
  /// A map from every node's scan at its optimised pose.
  [[nodiscard]] LogOddsGrid buildMap(const LogOddsGridOptions& grid, const Pose2D& laser_in_robot) const;
  /// Every node's scan at its optimised pose, drawn into `map` (a map that
  /// holds what was mapped before, as after a restart).
  void drawNodes(LogOddsGrid& map, const Pose2D& laser_in_robot) const;

  /// A constraint as the graph holds it: the node's pose relative to the
  /// node that started the submap.
  struct ConstraintView {
    int submap_first_node;
    int node;
    Pose2D relative;
    bool loop;
    bool active;  ///< false: a loop closure set aside as inconsistent
  };
  [[nodiscard]] std::vector<ConstraintView> constraints() const;

  /// The loop closures rejected so far, and why: candidates dropped by the
  /// search (the newest kMaxRejectionRecords of them) and, after them, the
  /// constraints the last optimisation set aside.
  static constexpr std::size_t kMaxRejectionRecords = 4096;
  [[nodiscard]] std::vector<RejectedClosure> rejectedClosures() const;

  /// Node scans, compact submaps and cached pyramids.
  [[nodiscard]] std::size_t memoryBytes() const noexcept;

 private:
  struct Node {
    double time_s;
    Pose2D local;
    std::array<double, 3> global;
    std::vector<Eigen::Vector2d> points;
    std::vector<int> submaps;
  };
  struct SubmapState {
    Pose2D origin_local;
    int first_node;
    std::array<double, 3> global;
    /// Once finished: its finest levels (those refinement uses), compact.
    std::vector<CompactGrid> frozen;
    [[nodiscard]] bool finished() const noexcept { return !frozen.empty(); }
  };
  struct CachedMatcher {
    int submap{-1};
    std::uint64_t last_use{0};
    std::unique_ptr<BranchAndBoundMatcher> matcher;
  };
  struct Constraint {
    int submap;
    int node;
    Pose2D relative;  ///< the node in the submap's origin frame
    bool loop;
    bool active{true};
    double score{0.0};  ///< a loop closure's refined match score
  };

  void searchLoopClosures(int node);
  /// One Ceres solve of the active constraints, loop closures under `kernel`.
  void solve(PoseGraphOptions::LoopKernel kernel);
  [[nodiscard]] double residualSigmas(const Constraint& c) const;
  SubmapState& submapState(int id, const Pose2D& origin_local);
  /// The search pyramid of a finished submap, from the cache or rebuilt.
  const BranchAndBoundMatcher& matcherFor(int id, const SubmapState& state);
  void recordRejection(const RejectedClosure& r);

  PoseGraphOptions options_;
  std::vector<Node> nodes_;
  std::map<int, SubmapState> submaps_;
  std::vector<Constraint> constraints_;
  std::vector<std::pair<double, int>> candidates_;
  std::vector<CachedMatcher> matchers_;
  BranchAndBoundMatcher::BuildScratch scratch_;
  std::uint64_t matcher_uses_{0};
  std::vector<RejectedClosure> search_rejections_;  ///< a ring of the newest
  std::size_t search_rejections_next_{0};
  int latest_submap_{-1};
  PoseGraphStatistics stats_;
};

}  // namespace usard::slam
