#pragma once

// The world model's MapQuery over a SLAM occupancy grid: how far along a
// horizontal ray the map shows its first occupied cell. The grid may sit in
// another frame than the world model's map (the front end's frame, before
// loop closure's correction): `grid_from_map` maps one into the other.

#include <optional>

#include <Eigen/Core>

#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::worldmodel {

class GridMapQuery final : public MapQuery {
 public:
  /// `occupied_probability`: a cell at or above it is a wall. Unknown cells
  /// are not. The grid must outlive the query.
  GridMapQuery(const slam::LogOddsGrid& grid, const Pose2D& grid_from_map, double occupied_probability = 0.65) noexcept
      : grid_(grid), grid_from_map_(grid_from_map), occupied_probability_(occupied_probability) {}

  [[nodiscard]] std::optional<double> firstOccupied(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                                                    double max_m) const noexcept override;

 private:
  const slam::LogOddsGrid& grid_;
  Pose2D grid_from_map_;
  double occupied_probability_;
};

}  // namespace usard::worldmodel
