// The log-odds grid: hector's update rules with hand-computed values, the
// clamps, and growth that keeps every cell.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::slam {
namespace {

const float kFree = std::log(0.4F / 0.6F);      // -0.4055
const float kOccupied = std::log(0.9F / 0.1F);  // +2.1972

LogOddsGridOptions tenCentimetres() {
  LogOddsGridOptions o;
  o.resolution_m = 0.1;
  o.growth_margin_cells = 8;
  return o;
}

TEST(LogOddsGrid, OneBeamFreesTheRayAndOccupiesTheEndpoint) {
  LogOddsGrid grid(tenCentimetres());
  const std::vector<Eigen::Vector2d> end{{0.5, 0.0}};
  grid.applyScan({0.0, 0.0}, end);
  for (int x = 0; x < 5; ++x) EXPECT_NEAR(grid.logOdds({x, 0}), kFree, 1e-5) << x;
  EXPECT_NEAR(grid.logOdds({5, 0}), kOccupied, 1e-5);
  EXPECT_NEAR(grid.probability({5, 0}), 0.9, 1e-5);
  EXPECT_NEAR(grid.probability({2, 0}), 0.4, 1e-5);
  EXPECT_EQ(grid.logOdds({6, 0}), 0.0F) << "past the endpoint nothing is known";
  EXPECT_FALSE(grid.isKnown({6, 0}));
  EXPECT_EQ(grid.probability({6, 0}), 0.5F);
  EXPECT_EQ(grid.knownCells(), 6U);
}

TEST(LogOddsGrid, ACellIsFreedOncePerScanHoweverManyRaysCrossIt) {
  LogOddsGrid grid(tenCentimetres());
  // Three beams fanning out from the origin share the cells near it.
  const std::vector<Eigen::Vector2d> ends{{1.0, 0.0}, {1.0, 0.1}, {1.0, -0.1}};
  grid.applyScan({0.0, 0.0}, ends);
  EXPECT_NEAR(grid.logOdds({0, 0}), kFree, 1e-5);
  EXPECT_NEAR(grid.logOdds({1, 0}), kFree, 1e-5);
  grid.applyScan({0.0, 0.0}, ends);
  EXPECT_NEAR(grid.logOdds({1, 0}), 2 * kFree, 1e-5) << "one update per scan, two scans";
}

TEST(LogOddsGrid, AnEndpointOnAnotherRaysPathIsOccupiedWithItsFreeUpdateUndone) {
  LogOddsGrid grid(tenCentimetres());
  // The first beam passes through (3, 0); the second ends there.
  const std::vector<Eigen::Vector2d> ends{{0.8, 0.0}, {0.3, 0.0}};
  grid.applyScan({0.0, 0.0}, ends);
  EXPECT_NEAR(grid.logOdds({3, 0}), kOccupied, 1e-5) << "occupied wins, the free update is reverted";
  // The same, with the endpoint first: the later ray does not free it.
  LogOddsGrid other(tenCentimetres());
  const std::vector<Eigen::Vector2d> reversed{{0.3, 0.0}, {0.8, 0.0}};
  other.applyScan({0.0, 0.0}, reversed);
  EXPECT_NEAR(other.logOdds({3, 0}), kOccupied, 1e-5);
  // Two endpoints in one cell: one occupied update.
  LogOddsGrid twice(tenCentimetres());
  const std::vector<Eigen::Vector2d> same{{0.5, 0.0}, {0.52, 0.01}};
  twice.applyScan({0.0, 0.0}, same);
  EXPECT_NEAR(twice.logOdds({5, 0}), kOccupied, 1e-5);
}

TEST(LogOddsGrid, BothEndsAreClampedSoTheMapCanChange) {
  LogOddsGridOptions o = tenCentimetres();
  o.min_log_odds = -2.0F;
  o.max_log_odds = 3.0F;
  LogOddsGrid grid(o);
  const std::vector<Eigen::Vector2d> end{{0.5, 0.0}};
  for (int i = 0; i < 20; ++i) grid.applyScan({0.0, 0.0}, end);
  EXPECT_FLOAT_EQ(grid.logOdds({5, 0}), 3.0F);
  EXPECT_FLOAT_EQ(grid.logOdds({1, 0}), -2.0F);
  // A wall that went away: rays now pass through (5, 0) to (1.0, 0).
  const std::vector<Eigen::Vector2d> farther{{1.0, 0.0}};
  int scans = 0;
  while (grid.probability({5, 0}) > 0.5F && scans < 100) {
    grid.applyScan({0.0, 0.0}, farther);
    ++scans;
  }
  EXPECT_EQ(scans, 8) << "3.0 / 0.405 free updates carve a saturated wall away";
}

TEST(LogOddsGrid, DefaultUpdatesAreHectorsNodeDefaults) {
  const LogOddsGridOptions o;
  EXPECT_DOUBLE_EQ(o.free_probability, 0.4);
  EXPECT_DOUBLE_EQ(o.occupied_probability, 0.9);
  EXPECT_DOUBLE_EQ(o.resolution_m, 0.05);
}

TEST(LogOddsGrid, GrowsInEveryDirectionWithoutLosingCells) {
  LogOddsGrid grid(tenCentimetres());
  grid.setLogOdds({0, 0}, 1.5F);
  grid.setLogOdds({3, -2}, -0.7F);
  const CellBox before = grid.bounds();
  // Beams that end far outside the current bounds, on every side.
  const std::vector<Eigen::Vector2d> ends{{25.0, 0.0}, {-30.0, 1.0}, {0.0, 40.0}, {2.0, -35.0}};
  grid.applyScan({0.0, 0.0}, ends);
  const CellBox after = grid.bounds();
  EXPECT_LT(after.min.x, before.min.x);
  EXPECT_LT(after.min.y, before.min.y);
  EXPECT_GT(after.max.x, before.max.x);
  EXPECT_GT(after.max.y, before.max.y);
  EXPECT_TRUE(after.contains({250, 0}));
  EXPECT_TRUE(after.contains({-300, 10}));
  EXPECT_TRUE(after.contains({0, 400}));
  EXPECT_TRUE(after.contains({20, -350}));
  EXPECT_NEAR(grid.logOdds({250, 0}), kOccupied, 1e-5);
  EXPECT_NEAR(grid.logOdds({0, 400}), kOccupied, 1e-5);
  EXPECT_NEAR(grid.logOdds({3, -2}), -0.7F, 1e-6) << "a cell off every ray keeps its value";
  // (0, 0) is the origin cell of every ray: freed once this scan.
  EXPECT_NEAR(grid.logOdds({0, 0}), 1.5F + kFree, 1e-5);
}

TEST(LogOddsGrid, GrowsByAQuarterOfItsSizeSoALongDriveCopiesItRarely) {
  LogOddsGrid grid(tenCentimetres());
  // A robot driving 500 m east, every 10 cm one 10 m beam ahead and one
  // 5 m to its left.
  int growths = 0;
  CellBox last{{0, 0}, {-1, -1}};
  for (int step = 0; step < 5000; ++step) {
    const double x = 0.1 * step;
    const std::vector<Eigen::Vector2d> ends{{x + 10.0, 0.0}, {x + 0.05, 5.05}};
    grid.applyScan({x, 0.0}, ends);
    const CellBox now = grid.bounds();
    if (now.min.x != last.min.x || now.max.x != last.max.x || now.max.y != last.max.y) ++growths;
    last = now;
  }
  // Fixed 64-cell steps would need about 80 growths for the 5,100 cells.
  EXPECT_LE(growths, 20);
  EXPECT_TRUE(grid.bounds().contains({5099, 0}));
  EXPECT_NEAR(grid.logOdds({4999, 50}), kOccupied, 1e-5);
  EXPECT_NEAR(grid.logOdds({300, 50}), kOccupied, 1e-5) << "an early endpoint is still there";
}

}  // namespace
}  // namespace usard::slam
