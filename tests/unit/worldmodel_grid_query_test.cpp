// GridMapQuery: the first occupied cell along a ray of a SLAM grid, in the
// world model's map frame.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "usard/core/worldmodel/grid_map_query.hpp"

namespace usard::worldmodel {
namespace {

/// A 0.05 m grid with a wall of occupied cells at x = 3 m, y in [-2, 2] m,
/// and the cells between the origin and it seen free.
slam::LogOddsGrid wallAtThreeMetres() {
  slam::LogOddsGridOptions o;
  o.resolution_m = 0.05;
  slam::LogOddsGrid g(o);
  g.growToContain({{-20, -60}, {100, 60}});
  for (int y = -40; y <= 40; ++y) {
    for (int x = 0; x < 60; ++x) g.setLogOdds({x, y}, -2.0F);
    g.setLogOdds({60, y}, 3.0F);
  }
  return g;
}

TEST(GridMapQuery, FindsTheWallAlongTheRayWithinACell) {
  const slam::LogOddsGrid g = wallAtThreeMetres();
  const GridMapQuery q(g, Pose2D{});
  const auto straight = q.firstOccupied({0.0, 0.0}, {5.0, 0.0}, 10.0);
  ASSERT_TRUE(straight.has_value());
  EXPECT_NEAR(*straight, 2.975, 0.03);  // the wall cell spans [2.975, 3.025)
  // At 30 degrees the wall is 3 / cos(30) away.
  const double a = std::numbers::pi / 6;
  const auto slanted = q.firstOccupied({0.0, 0.0}, {std::cos(a), std::sin(a)}, 10.0);
  ASSERT_TRUE(slanted.has_value());
  EXPECT_NEAR(*slanted, 2.975 / std::cos(a), 0.06);
  // Looking no farther than 2 m, or away from it, or through unknown cells.
  EXPECT_FALSE(q.firstOccupied({0.0, 0.0}, {5.0, 0.0}, 2.0).has_value());
  EXPECT_FALSE(q.firstOccupied({0.0, 0.0}, {-5.0, 0.0}, 10.0).has_value());
  EXPECT_FALSE(q.firstOccupied({0.0, 2.5}, {5.0, 2.5}, 10.0).has_value()) << "above the wall's end";
  EXPECT_FALSE(q.firstOccupied({1.0, 1.0}, {1.0, 1.0}, 10.0).has_value()) << "no direction";
}

TEST(GridMapQuery, TheGridsFrameIsNotTheMapsFrame) {
  const slam::LogOddsGrid g = wallAtThreeMetres();
  // The grid is the map turned by -90 degrees: the map's point (0, 5) is
  // the grid's (5, 0), beyond the wall.
  const GridMapQuery q(g, Pose2D{0.0, 0.0, -std::numbers::pi / 2});
  const auto hit = q.firstOccupied({0.0, 0.0}, {0.0, 5.0}, 10.0);
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(*hit, 2.975, 0.03);
  // Shifted by a metre: the wall is a metre nearer.
  const GridMapQuery shifted(g, Pose2D{1.0, 0.0, 0.0});
  const auto near = shifted.firstOccupied({0.0, 0.0}, {5.0, 0.0}, 10.0);
  ASSERT_TRUE(near.has_value());
  EXPECT_NEAR(*near, 1.975, 0.03);
}

TEST(GridMapQuery, AnEmptyGridAndBadInputFindNothing) {
  slam::LogOddsGrid empty(slam::LogOddsGridOptions{});
  EXPECT_FALSE(GridMapQuery(empty, Pose2D{}).firstOccupied({0, 0}, {1, 0}, 5.0).has_value());
  const slam::LogOddsGrid g = wallAtThreeMetres();
  const GridMapQuery q(g, Pose2D{});
  EXPECT_FALSE(q.firstOccupied({NAN, 0}, {1, 0}, 5.0).has_value());
  EXPECT_FALSE(q.firstOccupied({0, 0}, {1, 0}, NAN).has_value());
  EXPECT_FALSE(q.firstOccupied({0, 0}, {1, 0}, -1.0).has_value());
  // A huge max_m is bounded by the cells it may cross, and still finds the wall.
  EXPECT_TRUE(q.firstOccupied({0, 0}, {1, 0}, 1e6).has_value());
}

}  // namespace
}  // namespace usard::worldmodel
