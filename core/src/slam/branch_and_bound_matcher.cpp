#include "usard/core/slam/branch_and_bound_matcher.hpp"

#include <algorithm>
#include <cmath>

namespace usard::slam {

// Level k holds, at cell (x, y), the maximum of level 0 over the block
// [x, x + 2^k) x [y, y + 2^k): an upper bound for every translation that
// starts in that block. Built by doubling: max of two half-size blocks in x,
// then in y. Cells past the grid count as unknown-free (0).
BranchAndBoundMatcher::BranchAndBoundMatcher(const LogOddsGrid& grid, const BranchAndBoundOptions& options)
    : options_(options), resolution_(grid.resolution()), origin_(grid.bounds().min) {
  const CellBox b = grid.bounds();
  Level base{b.width(), b.height(), {}};
  base.values.resize(static_cast<std::size_t>(base.width) * static_cast<std::size_t>(base.height));
  const std::span<const float> p = grid.probabilities();
  const std::span<const float> l = grid.logOddsValues();
  std::vector<std::uint8_t> sharp(base.values.size());
  for (std::size_t i = 0; i < sharp.size(); ++i) {
    // Unknown cells (L == 0 exactly) score 0: only observed walls count.
    sharp[i] = l[i] == 0.0F ? 0 : static_cast<std::uint8_t>(std::lround(255.0F * p[i]));
  }
  // Walls are one cell thick, so a pose half a cell off the discretisation
  // would lose half its points to the free cells beside them, and a wrong
  // pose that happens to sit on the lattice would win. Each cell therefore
  // scores the best of its 3x3 neighbourhood, discounted with distance;
  // Gauss-Newton refines the result afterwards.
  const auto at = [&](int x, int y) -> int {
    if (x < 0 || y < 0 || x >= base.width || y >= base.height) return 0;
    return sharp[static_cast<std::size_t>(y) * static_cast<std::size_t>(base.width) + static_cast<std::size_t>(x)];
  };
  for (int y = 0; y < base.height; ++y) {
    for (int x = 0; x < base.width; ++x) {
      int best = at(x, y) * 8;
      best = std::max({best, at(x - 1, y) * 7, at(x + 1, y) * 7, at(x, y - 1) * 7, at(x, y + 1) * 7});
      best = std::max({best, at(x - 1, y - 1) * 6, at(x + 1, y - 1) * 6, at(x - 1, y + 1) * 6, at(x + 1, y + 1) * 6});
      base.values[static_cast<std::size_t>(y) * static_cast<std::size_t>(base.width) + static_cast<std::size_t>(x)] =
          static_cast<std::uint8_t>(best / 8);
    }
  }
  levels_.push_back(std::move(base));
  std::vector<std::uint8_t> row_max;
  for (int k = 1; k < std::max(1, options.depth); ++k) {
    const Level& prev = levels_.back();
    const int half = 1 << (k - 1);
    Level next{prev.width, prev.height, {}};
    next.values.assign(prev.values.size(), 0);
    row_max.assign(prev.values.size(), 0);
    for (int y = 0; y < prev.height; ++y) {
      for (int x = 0; x < prev.width; ++x) {
        const auto i = static_cast<std::size_t>(y) * static_cast<std::size_t>(prev.width) + static_cast<std::size_t>(x);
        const std::uint8_t right = x + half < prev.width ? prev.values[i + static_cast<std::size_t>(half)] : 0;
        row_max[i] = std::max(prev.values[i], right);
      }
    }
    for (int y = 0; y < prev.height; ++y) {
      for (int x = 0; x < prev.width; ++x) {
        const auto i = static_cast<std::size_t>(y) * static_cast<std::size_t>(prev.width) + static_cast<std::size_t>(x);
        const std::uint8_t up = y + half < prev.height
                                    ? row_max[i + static_cast<std::size_t>(half) * static_cast<std::size_t>(prev.width)]
                                    : 0;
        next.values[i] = std::max(row_max[i], up);
      }
    }
    levels_.push_back(std::move(next));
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
  if (x < 0 || y < 0 || x >= level.width || y >= level.height) return 0;
  return level
      .values[static_cast<std::size_t>(y) * static_cast<std::size_t>(level.width) + static_cast<std::size_t>(x)];
}

std::optional<BranchAndBoundResult> BranchAndBoundMatcher::match(std::span<const Eigen::Vector2d> points_robot,
                                                                 const Pose2D& guess) const {
  if (points_robot.empty()) return std::nullopt;
  // Angular step: the farthest point moves by at most one cell.
  double max_range = 0.0;
  for (const auto& p : points_robot) max_range = std::max(max_range, p.norm());
  const double angular_step =
      std::acos(std::clamp(1.0 - resolution_ * resolution_ / (2.0 * max_range * max_range), -1.0, 1.0));
  const int angular_steps = static_cast<int>(std::ceil(options_.angular_window_rad / std::max(angular_step, 1e-4)));
  const int linear_cells = static_cast<int>(std::ceil(options_.linear_window_m / resolution_));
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
