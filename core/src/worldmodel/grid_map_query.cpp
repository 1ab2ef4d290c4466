#include "usard/core/worldmodel/grid_map_query.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace usard::worldmodel {

std::optional<double> GridMapQuery::firstOccupied(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                                                  double max_m) const noexcept {
  if (grid_.empty() || !(max_m > 0.0)) return std::nullopt;
  const double c = std::cos(grid_from_map_.yaw);
  const double s = std::sin(grid_from_map_.yaw);
  const auto toGrid = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2d{c * p.x() - s * p.y() + grid_from_map_.x, s * p.x() + c * p.y() + grid_from_map_.y};
  };
  const Eigen::Vector2d a = toGrid(from);
  const Eigen::Vector2d d = toGrid(to) - a;
  const double length = d.norm();
  if (!(length > 1e-9) || !std::isfinite(length)) return std::nullopt;
  const Eigen::Vector2d step = d / length;
  // Cell by cell along the ray (Amanatides and Woo): each cell it crosses
  // is looked at once, however the ray runs.
  const double res = grid_.resolution();
  // Cells are centred on integer cell coordinates (LogOddsGrid::cellOf):
  // shifted by half a cell, each spans [k, k + 1).
  const Eigen::Vector2d cell = a / res + Eigen::Vector2d(0.5, 0.5);
  slam::CellIndex at{static_cast<int>(std::floor(cell.x())), static_cast<int>(std::floor(cell.y()))};
  const int step_x = step.x() > 0 ? 1 : -1;
  const int step_y = step.y() > 0 ? 1 : -1;
  const auto firstCrossing = [](double p, double dir, int sign) {
    if (std::abs(dir) < 1e-12) return std::numeric_limits<double>::infinity();
    const double boundary = sign > 0 ? std::floor(p) + 1.0 : std::floor(p);
    return (boundary - p) / dir;
  };
  double next_x = firstCrossing(cell.x(), step.x(), step_x) * res;
  double next_y = firstCrossing(cell.y(), step.y(), step_y) * res;
  const double delta_x =
      std::abs(step.x()) < 1e-12 ? std::numeric_limits<double>::infinity() : res / std::abs(step.x());
  const double delta_y =
      std::abs(step.y()) < 1e-12 ? std::numeric_limits<double>::infinity() : res / std::abs(step.y());
  const slam::CellBox box = grid_.bounds();
  // No wall lies beyond the grid's farthest corner: that bounds the walk
  // whatever max_m is.
  double reach = 0.0;
  for (const int x : {box.min.x, box.max.x + 1}) {
    for (const int y : {box.min.y, box.max.y + 1}) {
      reach = std::max(reach, (Eigen::Vector2d(x - 0.5, y - 0.5) * res - a).norm());
    }
  }
  max_m = std::min(max_m, reach);
  double travelled = 0.0;
  const int max_cells = static_cast<int>(std::ceil(max_m / res)) * 2 + 2;
  for (int i = 0; i < max_cells && travelled <= max_m; ++i) {
    if (box.contains(at) && grid_.isKnown(at) && grid_.probability(at) >= occupied_probability_) return travelled;
    if (next_x < next_y) {
      travelled = next_x;
      next_x += delta_x;
      at.x += step_x;
    } else {
      travelled = next_y;
      next_y += delta_y;
      at.y += step_y;
    }
  }
  return std::nullopt;
}

}  // namespace usard::worldmodel
