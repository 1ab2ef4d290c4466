#include "usard/core/slam/branch_and_bound_matcher.hpp"

#include "usard/core/slam/compact_grid.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace usard::slam {

// Level k holds, at cell (x, y), the maximum of level 0 over the block
// [x, x + 2^k) x [y, y + 2^k): an upper bound for every translation that
// starts in that block. Built by doubling: max of two half-size blocks in x,
// then in y. Cells past the grid count as unknown-free (0).
BranchAndBoundMatcher::BranchAndBoundMatcher(const LogOddsGrid& grid, const BranchAndBoundOptions& options)
    : BranchAndBoundMatcher(grid, options, grid.bounds()) {}

BranchAndBoundMatcher::BranchAndBoundMatcher(const LogOddsGrid& grid, const BranchAndBoundOptions& options,
                                             const CellBox& region)
    : options_(options) {
  rebuild(grid, region);
}

BranchAndBoundMatcher::BranchAndBoundMatcher(const CompactGrid& grid, const BranchAndBoundOptions& options)
    : options_(options) {
  rebuild(grid, grid.bounds(), scratch_);
  scratch_ = {};
}

CellBox BranchAndBoundMatcher::prepare(double resolution, const CellBox& grid_bounds, const CellBox& region,
                                       BuildScratch& scratch) {
  resolution_ = resolution;
  const CellBox& g = grid_bounds;
  const CellBox b{{std::max(region.min.x, g.min.x), std::max(region.min.y, g.min.y)},
                  {std::min(region.max.x, g.max.x), std::min(region.max.y, g.max.y)}};
  origin_ = b.min;
  const int width = std::max(0, b.width());
  const int height = std::max(0, b.height());
  const auto cells = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  levels_.resize(static_cast<std::size_t>(std::max(1, options_.depth)));
  for (std::size_t k = 0; k < levels_.size(); ++k) {
    Level& level = levels_[k];
    level.width = width;
    level.height = height;
    level.span = 1 << k;
    level.values.resize(cells);  // every cell is written by buildLevels
  }
  scratch.sharp.assign(static_cast<std::size_t>(width + 2) * static_cast<std::size_t>(height + 2), 0);
  scratch.row_max.resize(cells);
  return b;
}

void BranchAndBoundMatcher::rebuild(const LogOddsGrid& grid, const CellBox& region) {
  const CellBox g = grid.empty() ? CellBox{{0, 0}, {-1, -1}} : grid.bounds();
  const CellBox b = prepare(grid.resolution(), g, region, scratch_);
  // Unknown cells (L == 0 exactly) score 0: only observed walls count. The
  // copy has a one-cell border read from the grid itself, so that cells just
  // outside the region still count in the neighbourhood below.
  const std::span<const float> p = grid.probabilities();
  const std::span<const float> l = grid.logOddsValues();
  const int sw = b.width() + 2;
  if (b.width() > 0 && b.height() > 0) {
    const int x0 = std::max(b.min.x - 1, g.min.x), x1 = std::min(b.max.x + 1, g.max.x);
    for (int y = std::max(b.min.y - 1, g.min.y); y <= std::min(b.max.y + 1, g.max.y); ++y) {
      const std::size_t src = grid.offsetOf({x0, y});
      std::uint8_t* dst = &scratch_.sharp[static_cast<std::size_t>(y - b.min.y + 1) * static_cast<std::size_t>(sw) +
                                          static_cast<std::size_t>(x0 - b.min.x + 1)];
      for (int i = 0; i <= x1 - x0; ++i) {
        const std::size_t k = src + static_cast<std::size_t>(i);
        // Probabilities lie in [0, 1]: adding 0.5 and truncating rounds.
        dst[i] = l[k] == 0.0F ? 0 : static_cast<std::uint8_t>(255.0F * p[k] + 0.5F);
      }
    }
  }
  buildLevels(scratch_);
}

void BranchAndBoundMatcher::rebuild(const CompactGrid& grid, const CellBox& region, BuildScratch& scratch) {
  const CellBox g = grid.bounds();
  const CellBox b = prepare(grid.resolution(), g, region, scratch);
  // As above; the grid has no cells outside its box of observed ones, and
  // a cell never observed scores 0.
  const int sw = b.width() + 2;
  if (b.width() > 0 && b.height() > 0) {
    const int x0 = std::max(b.min.x - 1, g.min.x), x1 = std::min(b.max.x + 1, g.max.x);
    std::array<std::uint8_t, 256> value_of_code{};
    for (int code = 1; code < 256; ++code) {
      const float p = grid.probabilityOfCode(static_cast<std::uint8_t>(code));
      value_of_code[static_cast<std::size_t>(code)] = static_cast<std::uint8_t>(255.0F * p + 0.5F);
    }
    for (int y = std::max(b.min.y - 1, g.min.y); y <= std::min(b.max.y + 1, g.max.y); ++y) {
      std::uint8_t* dst = &scratch.sharp[static_cast<std::size_t>(y - b.min.y + 1) * static_cast<std::size_t>(sw) +
                                         static_cast<std::size_t>(x0 - b.min.x + 1)];
      for (int i = 0; i <= x1 - x0; ++i) dst[i] = value_of_code[grid.code({x0 + i, y})];
    }
  }
  buildLevels(scratch);
}

void BranchAndBoundMatcher::buildLevels(BuildScratch& scratch) {
  const int width = levels_.front().width;
  const int height = levels_.front().height;
  const int sw = width + 2;
  const std::vector<std::uint8_t>& sharp = scratch.sharp;
  std::vector<std::uint8_t>& row_max = scratch.row_max;
  // Walls are one cell thick, so a pose half a cell off the discretisation
  // would lose half its points to the free cells beside them, and a wrong
  // pose that happens to sit on the lattice would win. Each cell therefore
  // scores the best of its 3x3 neighbourhood, discounted with distance;
  // Gauss-Newton refines the result afterwards.
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* up = &sharp[static_cast<std::size_t>(y) * static_cast<std::size_t>(sw) + 1];
    const std::uint8_t* mid = up + sw;
    const std::uint8_t* down = mid + sw;
    std::uint8_t* out = &levels_.front().values[static_cast<std::size_t>(y) * static_cast<std::size_t>(width)];
    for (int x = 0; x < width; ++x) {
      const int edge = std::max({mid[x - 1], mid[x + 1], up[x], down[x]});
      const int corner = std::max({up[x - 1], up[x + 1], down[x - 1], down[x + 1]});
      out[x] = static_cast<std::uint8_t>(std::max({mid[x] * 8, edge * 7, corner * 6}) / 8);
    }
  }
  // Level k from level k-1 by doubling: the max of two half-size blocks in
  // x, then in y. Cells past the region count as unknown (0).
  const auto w = static_cast<std::size_t>(width);
  for (std::size_t k = 1; k < levels_.size(); ++k) {
    const std::vector<std::uint8_t>& prev = levels_[k - 1].values;
    std::vector<std::uint8_t>& next = levels_[k].values;
    const int half = 1 << (k - 1);
    for (int y = 0; y < height; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < width; ++x) {
        const std::uint8_t right = x + half < width ? prev[row + static_cast<std::size_t>(x + half)] : 0;
        row_max[row + static_cast<std::size_t>(x)] = std::max(prev[row + static_cast<std::size_t>(x)], right);
      }
    }
    for (int y = 0; y < height; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      const std::size_t up = static_cast<std::size_t>(y + half) * w;
      for (int x = 0; x < width; ++x) {
        const std::uint8_t above = y + half < height ? row_max[up + static_cast<std::size_t>(x)] : 0;
        next[row + static_cast<std::size_t>(x)] = std::max(row_max[row + static_cast<std::size_t>(x)], above);
      }
    }
  }
}

std::size_t BranchAndBoundMatcher::memoryBytes() const noexcept {
  std::size_t bytes = 0;
  for (const auto& l : levels_) bytes += l.values.capacity();
  return bytes;
}

double BranchAndBoundMatcher::scoreAt(std::span<const Eigen::Vector2d> points_robot,
                                      const Pose2D& pose) const noexcept {
  if (points_robot.empty() || levels_.empty()) return 0.0;
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  int sum = 0;
  for (const auto& p : points_robot) {
    const double u = (c * p.x() - s * p.y() + pose.x) / resolution_;
    const double v = (s * p.x() + c * p.y() + pose.y) / resolution_;
    sum += valueAt(levels_.front(), static_cast<int>(std::lround(u)) - origin_.x,
                   static_cast<int>(std::lround(v)) - origin_.y);
  }
  return static_cast<double>(sum) / (255.0 * static_cast<double>(points_robot.size()));
}

int BranchAndBoundMatcher::valueAt(const Level& level, int x, int y) const noexcept {
  if (x < 0 || y < 0 || x >= level.width || y >= level.height) {
    // A block that starts before the region but reaches into it: the
    // region's first block along that axis holds all of its cells inside
    // and more, so it is still an upper bound (a grid cropped to its
    // observed cells has no margin to hold such blocks).
    if (x + level.span <= 0 || y + level.span <= 0) return 0;
    x = std::max(x, 0);
    y = std::max(y, 0);
    if (x >= level.width || y >= level.height) return 0;
  }
  return level
      .values[static_cast<std::size_t>(y) * static_cast<std::size_t>(level.width) + static_cast<std::size_t>(x)];
}

BranchAndBoundMatcher::Discretization BranchAndBoundMatcher::discretize(
    double resolution_m, const BranchAndBoundOptions& options, std::span<const Eigen::Vector2d> points_robot) noexcept {
  double max_range = 0.0;
  for (const auto& p : points_robot) max_range = std::max(max_range, p.norm());
  const double r = std::max(max_range, resolution_m);
  const double angular_step = std::acos(std::clamp(1.0 - resolution_m * resolution_m / (2.0 * r * r), -1.0, 1.0));
  return {angular_step, static_cast<int>(std::ceil(options.angular_window_rad / std::max(angular_step, 1e-4))),
          static_cast<int>(std::ceil(options.linear_window_m / resolution_m))};
}

CellBox BranchAndBoundMatcher::searchRegion(double resolution_m, const BranchAndBoundOptions& options,
                                            std::span<const Eigen::Vector2d> points_robot, const Pose2D& guess) {
  const Discretization d = discretize(resolution_m, options, points_robot);
  // The rotated points, as match() places them, then every translation the
  // search and its bounds reach (the top level's blocks overhang the window).
  // Every 8th rotation: a point moves at most one cell per step, so at most
  // 4 cells between the samples' bounds and the skipped rotations'.
  constexpr int kSampleEvery = 8;
  double min_u = 0.0, min_v = 0.0, max_u = 0.0, max_v = 0.0;
  for (int r = -d.angular_steps;; r = std::min(r + kSampleEvery, d.angular_steps)) {
    const double yaw = guess.yaw + r * d.angular_step;
    const double c = std::cos(yaw), s = std::sin(yaw);
    for (const auto& p : points_robot) {
      const double u = c * p.x() - s * p.y(), v = s * p.x() + c * p.y();
      min_u = std::min(min_u, u);
      max_u = std::max(max_u, u);
      min_v = std::min(min_v, v);
      max_v = std::max(max_v, v);
    }
    if (r == d.angular_steps) break;
  }
  const int top_step = 1 << (std::max(1, options.depth) - 1);
  const int margin = kSampleEvery / 2 + 2;
  const int before = d.linear_cells + margin, after = d.linear_cells + top_step + margin;
  const auto cell = [&](double metres) { return static_cast<int>(std::floor(metres / resolution_m)); };
  return {{cell(guess.x + min_u) - before, cell(guess.y + min_v) - before},
          {cell(guess.x + max_u) + after, cell(guess.y + max_v) + after}};
}

std::optional<BranchAndBoundResult> BranchAndBoundMatcher::match(std::span<const Eigen::Vector2d> points_robot,
                                                                 const Pose2D& guess) const {
  if (points_robot.empty()) return std::nullopt;
  const Discretization d = discretize(resolution_, options_, points_robot);
  const double angular_step = d.angular_step;
  const int angular_steps = d.angular_steps;
  const int linear_cells = d.linear_cells;
  const int top = static_cast<int>(levels_.size()) - 1;
  const int top_step = 1 << top;

  // Each rotated scan, as integer cell offsets relative to the guess's
  // position rounded to a cell.
  const Eigen::Vector2d guess_cell = Eigen::Vector2d(guess.x, guess.y) / resolution_;
  const int gx = static_cast<int>(std::lround(guess_cell.x())) - origin_.x;
  const int gy = static_cast<int>(std::lround(guess_cell.y())) - origin_.y;
  const double fx = guess_cell.x() - std::round(guess_cell.x());
  const double fy = guess_cell.y() - std::round(guess_cell.y());
  const std::size_t n = points_robot.size();
  const auto rotations = static_cast<std::size_t>(2 * angular_steps + 1);
  std::vector<Eigen::Vector2i> cells(rotations * n);
  for (std::size_t r = 0; r < rotations; ++r) {
    const double yaw = guess.yaw + (static_cast<double>(r) - angular_steps) * angular_step;
    const double c = std::cos(yaw), s = std::sin(yaw);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& p = points_robot[i];
      const double u = (c * p.x() - s * p.y()) / resolution_ + fx;
      const double v = (s * p.x() + c * p.y()) / resolution_ + fy;
      cells[r * n + i] = {static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v))};
    }
  }
  const auto score = [&](int level, std::size_t r, int dx, int dy) {
    const Level& l = levels_[static_cast<std::size_t>(level)];
    int sum = 0;
    const Eigen::Vector2i* rc = &cells[r * n];
    for (std::size_t i = 0; i < n; ++i) sum += valueAt(l, gx + dx + rc[i].x(), gy + dy + rc[i].y());
    return sum;
  };
  struct Candidate {
    int level;
    std::size_t rotation;
    int dx;
    int dy;
    int score;
  };
  // Depth-first, best child first (Cartographer's order): good solutions
  // early make the bound prune most of the tree.
  std::vector<Candidate> roots;
  for (std::size_t r = 0; r < rotations; ++r) {
    for (int dx = -linear_cells; dx <= linear_cells; dx += top_step) {
      for (int dy = -linear_cells; dy <= linear_cells; dy += top_step) {
        roots.push_back({top, r, dx, dy, score(top, r, dx, dy)});
      }
    }
  }
  std::sort(roots.begin(), roots.end(), [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  // Branch and bound over the roots; `excluded` removes leaves (the upper
  // bounds of branches stay valid for any subset of their leaves).
  std::vector<Candidate> stack;
  const auto search = [&](int min_sum, const auto& excluded) {
    int best_score = min_sum - 1;
    std::optional<Candidate> best;
    for (const Candidate& root : roots) {
      if (root.score <= best_score) break;
      stack.clear();
      stack.push_back(root);
      while (!stack.empty()) {
        const Candidate c = stack.back();
        stack.pop_back();
        if (c.score <= best_score) continue;
        if (c.level == 0) {
          if (excluded(c)) continue;
          best_score = c.score;
          best = c;
          continue;
        }
        const int half = 1 << (c.level - 1);
        Candidate children[4];
        int count = 0;
        for (int ox : {0, half}) {
          for (int oy : {0, half}) {
            const int dx = c.dx + ox, dy = c.dy + oy;
            if (dx > linear_cells || dy > linear_cells) continue;
            children[count++] = {c.level - 1, c.rotation, dx, dy, score(c.level - 1, c.rotation, dx, dy)};
          }
        }
        // Insertion sort, ascending: the best child ends on top of the stack.
        for (int a = 1; a < count; ++a) {
          for (int b = a; b > 0 && children[b].score < children[b - 1].score; --b)
            std::swap(children[b], children[b - 1]);
        }
        for (int k = 0; k < count; ++k) {
          if (children[k].score > best_score) stack.push_back(children[k]);  // best ends on top
        }
      }
    }
    return best;
  };
  const auto to_sum = [&](double s) { return static_cast<int>(std::ceil(s * 255.0 * static_cast<double>(n))); };
  const std::optional<Candidate> best = search(to_sum(options_.min_score), [](const Candidate&) { return false; });
  if (!best) return std::nullopt;
  BranchAndBoundResult result;
  // The translation is the guess's plus whole cells: the guess's fraction
  // of a cell went into the rotated offsets above.
  result.pose = {guess.x + best->dx * resolution_, guess.y + best->dy * resolution_,
                 normalizeAngle(guess.yaw + (static_cast<double>(best->rotation) - angular_steps) * angular_step)};
  result.score = static_cast<double>(best->score) / (255.0 * static_cast<double>(n));
  if (options_.ambiguity_radius_m > 0.0) {
    // The best pose farther than the radius from the winner: a corridor or a
    // row of identical rooms matches in more than one place.
    const double radius_cells = options_.ambiguity_radius_m / resolution_;
    const auto near_best = [&](const Candidate& c) {
      return std::hypot(c.dx - best->dx, c.dy - best->dy) < radius_cells;
    };
    const auto runner_up = search(to_sum(options_.ambiguity_floor * result.score), near_best);
    result.runner_up_score = runner_up ? static_cast<double>(runner_up->score) / (255.0 * static_cast<double>(n)) : 0.0;
  }
  return result;
}

}  // namespace usard::slam
