#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::slam {

class CompactGrid;

struct BranchAndBoundOptions {
  double linear_window_m{4.0};
  double angular_window_rad{0.35};
  /// Depth of the max-pooled pyramid: the coarsest level covers 2^(depth-1) cells.
  int depth{7};
  /// Candidates below this mean probability are not reported.
  double min_score{0.55};
  /// With a radius > 0, match() also finds the best pose at least this far
  /// from the winner (its runner-up), searched down to ambiguity_floor times
  /// the winner's score; lower runners-up report 0.
  double ambiguity_radius_m{0.0};
  double ambiguity_floor{0.8};
};

struct BranchAndBoundResult {
  Pose2D pose;
  double score{0.0};
  /// The runner-up's score (see BranchAndBoundOptions::ambiguity_radius_m).
  double runner_up_score{0.0};
};

/// Cartographer's fast correlative matcher: an exhaustive search over a
/// window of translations and rotations, pruned with max-pooled grids, that
/// finds the same best discretised pose as brute force. Built once per
/// finished (frozen) grid.
class BranchAndBoundMatcher {
 public:
  BranchAndBoundMatcher(const LogOddsGrid& grid, const BranchAndBoundOptions& options);
  /// Over the cells of `region` only (clipped to the grid): cheaper to build
  /// for one search, and exact for any search whose cells lie in it.
  BranchAndBoundMatcher(const LogOddsGrid& grid, const BranchAndBoundOptions& options, const CellBox& region);

  /// Over a frozen grid's observed cells (a finished submap).
  BranchAndBoundMatcher(const CompactGrid& grid, const BranchAndBoundOptions& options);

  /// The build's temporary copies of the grid; matchers built one after
  /// another may share one, so that each holds only its pyramid.
  struct BuildScratch {
    std::vector<std::uint8_t> sharp;    ///< the region's cells with a border
    std::vector<std::uint8_t> row_max;  ///< one doubling step in x
  };

  /// Rebuilds over another grid or region, reusing the storage (a matcher
  /// kept for repeated searches allocates only when the region grows).
  void rebuild(const LogOddsGrid& grid, const CellBox& region);
  void rebuild(const CompactGrid& grid, const CellBox& region, BuildScratch& scratch);
  [[nodiscard]] const BranchAndBoundOptions& options() const noexcept { return options_; }

  /// The cells a search of the window around `guess` can read: a matcher
  /// built over this region finds the same pose as one over the whole grid.
  [[nodiscard]] static CellBox searchRegion(double resolution_m, const BranchAndBoundOptions& options,
                                            std::span<const Eigen::Vector2d> points_robot, const Pose2D& guess);

  /// The best pose within the window around `guess` whose score reaches
  /// min_score, or nothing.
  [[nodiscard]] std::optional<BranchAndBoundResult> match(std::span<const Eigen::Vector2d> points_robot,
                                                          const Pose2D& guess) const;

  /// The search's score of one pose: the mean over the points of the
  /// nearest cell's probability (best of its 3x3 neighbourhood, unknown 0).
  [[nodiscard]] double scoreAt(std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose) const noexcept;

  [[nodiscard]] std::size_t memoryBytes() const noexcept;

 private:
  struct Level {
    int width;
    int height;
    int span;                          ///< 2^k: the block's side in finest cells
    std::vector<std::uint8_t> values;  ///< probability * 255, max over a 2^k x 2^k block
  };
  [[nodiscard]] int valueAt(const Level& level, int x, int y) const noexcept;
  /// Sizes the pyramid for `region` clipped to `grid_bounds`, and the
  /// scratch copy (zeroed, one-cell border); returns the clipped box.
  CellBox prepare(double resolution, const CellBox& grid_bounds, const CellBox& region, BuildScratch& scratch);
  /// The pyramid from the scratch copy of the cells.
  void buildLevels(BuildScratch& scratch);
  /// The rotation step (the farthest point moves by at most one cell) and
  /// the number of steps on each side of the guess.
  struct Discretization {
    double angular_step;
    int angular_steps;
    int linear_cells;
  };
  [[nodiscard]] static Discretization discretize(double resolution_m, const BranchAndBoundOptions& options,
                                                 std::span<const Eigen::Vector2d> points_robot) noexcept;

  BranchAndBoundOptions options_;
  double resolution_{0.05};
  CellIndex origin_{};  ///< the region's minimum cell, at offset 0
  std::vector<Level> levels_;
  BuildScratch scratch_;  ///< for rebuilds from a LogOddsGrid
};

}  // namespace usard::slam
