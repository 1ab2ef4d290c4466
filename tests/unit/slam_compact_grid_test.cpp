// The finished submaps' compact grids: the same map to within the 8-bit
// quantisation, only the observed cells stored, and matching on them
// (Gauss-Newton and branch and bound) finding the poses the full grid finds.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "slam_test_world.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/compact_grid.hpp"
#include "usard/core/slam/scan_matcher.hpp"

namespace usard::slam {
namespace {

using testing::mapOf;
using testing::roomWorld;
using testing::scanFrom;

constexpr double kOneDegreeRad = std::numbers::pi / 180.0;

TEST(CompactGrid, HoldsEveryObservedCellToWithinItsQuantisationAndNothingElse) {
  const LogOddsGrid g = mapOf(roomWorld(), {{0, 0, 0}, {3, 1, 1.0}, {-3, -1, -1.0}});
  const CompactGrid c(g);
  ASSERT_GT(g.knownCells(), 1000U);
  EXPECT_EQ(c.knownCells(), g.knownCells());
  const float step = (g.options().max_log_odds - g.options().min_log_odds) / 254.0F;
  const CellBox b = g.bounds();
  std::size_t checked = 0;
  for (int y = b.min.y; y <= b.max.y; ++y) {
    for (int x = b.min.x; x <= b.max.x; ++x) {
      const CellIndex cell{x, y};
      ASSERT_EQ(c.isKnown(cell), g.isKnown(cell)) << x << "," << y;
      if (!g.isKnown(cell)) {
        EXPECT_EQ(c.probability(cell), g.options().unknown_match_probability);
        continue;
      }
      EXPECT_NEAR(c.logOdds(cell), g.logOdds(cell), 0.5F * step + 1e-5F);
      EXPECT_NEAR(c.probability(cell), g.probability(cell), 0.005F);
      ++checked;
    }
  }
  EXPECT_EQ(checked, g.knownCells());
  // The box is the observed cells', not the grid's with its growth margin.
  EXPECT_GT(c.bounds().min.x, b.min.x);
  EXPECT_LT(c.bounds().max.y, b.max.y);
  EXPECT_FALSE(c.isKnown({c.bounds().min.x - 1, c.bounds().min.y}));
  EXPECT_FALSE(c.isKnown({1 << 20, -(1 << 20)}));
}

TEST(CompactGrid, StoresAboutOneBytePerObservedCellWhereTheGridStoresThirteenPerCellOfItsBox) {
  // An L-shaped run of rooms: much of its box is never seen.
  std::vector<testing::Segment> world;
  testing::addBox(world, 0, 0, 30, 3);
  testing::addBox(world, 27, 3, 30, 30);
  const LogOddsGrid g = mapOf(world, {{2, 1.5, 0}, {10, 1.5, 0}, {20, 1.5, 0}, {28.5, 10, 1.57}, {28.5, 20, 1.57}});
  const CompactGrid c(g);
  EXPECT_LT(static_cast<double>(c.memoryBytes()), 2.0 * static_cast<double>(c.knownCells()));
  EXPECT_LT(c.memoryBytes() * 10, g.memoryBytes()) << c.memoryBytes() << " vs " << g.memoryBytes();
}

TEST(CompactGrid, AnEmptyGridStaysEmpty) {
  LogOddsGridOptions o;
  const LogOddsGrid g(o);
  const CompactGrid c(g);
  EXPECT_TRUE(c.empty());
  EXPECT_FALSE(c.isKnown({0, 0}));
  const auto pts = scanFrom(roomWorld(), {0, 0, 0});
  EXPECT_FALSE(matchScan(c, pts, {0, 0, 0}, {}).valid);
  const BranchAndBoundMatcher bnb(c, {});
  EXPECT_FALSE(bnb.match(pts, {0, 0, 0}).has_value());
}

TEST(CompactGrid, GaussNewtonOnItEndsWhereItEndsOnTheFullGrid) {
  const auto world = roomWorld();
  const LogOddsGrid g = mapOf(world, {{0, 0, 0}, {2, 1, 1.0}, {-2, -1, -1.0}});
  const CompactGrid c(g);
  const Pose2D truth{0.3, -0.2, 0.05};
  const auto pts = scanFrom(world, truth);
  for (const Pose2D& guess : {Pose2D{0.4, -0.1, 0.08}, Pose2D{0.2, -0.3, 0.0}, Pose2D{0.35, -0.25, 0.1}}) {
    const MatchResult full = matchScan(g, pts, guess, {});
    const MatchResult compact = matchScan(c, pts, guess, {});
    ASSERT_TRUE(full.valid);
    ASSERT_TRUE(compact.valid);
    EXPECT_NEAR(compact.pose.x, full.pose.x, 0.005);
    EXPECT_NEAR(compact.pose.y, full.pose.y, 0.005);
    EXPECT_NEAR(compact.pose.yaw, full.pose.yaw, 0.1 * kOneDegreeRad);
    EXPECT_NEAR(compact.score, full.score, 0.01);
    EXPECT_NEAR(compact.pose.x, truth.x, 0.02);
    EXPECT_NEAR(scanScore(c, pts, compact.pose), scanScore(g, pts, full.pose), 0.01);
  }
}

TEST(CompactGrid, BranchAndBoundOnItFindsTheFullGridsPose) {
  const auto world = roomWorld();
  const LogOddsGrid g = mapOf(world, {{0, 0, 0}, {2, 1, 1.0}, {-2, -1, -1.0}});
  const CompactGrid c(g);
  BranchAndBoundOptions o;
  o.linear_window_m = 1.0;
  o.angular_window_rad = 10 * kOneDegreeRad;
  o.min_score = 0.3;
  const BranchAndBoundMatcher full(g, o);
  const BranchAndBoundMatcher compact(c, o);
  EXPECT_LT(compact.memoryBytes(), full.memoryBytes()) << "only the observed box";
  for (const Pose2D& truth : {Pose2D{0.7, 0.4, 0.3}, Pose2D{-1.5, 1.0, -0.4}, Pose2D{2.5, -2.0, 2.0}}) {
    const auto pts = scanFrom(world, truth);
    const Pose2D guess{truth.x - 0.6, truth.y + 0.5, truth.yaw - 6 * kOneDegreeRad};
    const auto a = full.match(pts, guess);
    const auto b = compact.match(pts, guess);
    ASSERT_TRUE(a.has_value());
    ASSERT_TRUE(b.has_value());
    EXPECT_NEAR(b->pose.x, a->pose.x, 0.051);
    EXPECT_NEAR(b->pose.y, a->pose.y, 0.051);
    EXPECT_NEAR(b->pose.yaw, a->pose.yaw, 1.0 * kOneDegreeRad);
    EXPECT_NEAR(b->score, a->score, 0.02);
    EXPECT_NEAR(b->pose.x, truth.x, 0.06);
    EXPECT_NEAR(b->pose.y, truth.y, 0.06);
  }
}

TEST(CompactGrid, ARebuiltMatcherSharingScratchEqualsAFreshOne) {
  const auto world = roomWorld();
  const CompactGrid a(mapOf(world, {{0, 0, 0}, {2, 1, 1.0}}));
  const CompactGrid b(mapOf(world, {{-2, -1, -1.0}, {3, 2, 2.0}}));
  BranchAndBoundOptions o;
  o.linear_window_m = 1.0;
  o.angular_window_rad = 10 * kOneDegreeRad;
  o.min_score = 0.3;
  BranchAndBoundMatcher reused(a, o);
  BranchAndBoundMatcher::BuildScratch scratch;
  reused.rebuild(b, b.bounds(), scratch);
  const BranchAndBoundMatcher fresh(b, o);
  const Pose2D truth{-1.0, 0.5, -0.5};
  const auto pts = scanFrom(world, truth);
  const auto r = reused.match(pts, {truth.x + 0.3, truth.y - 0.3, truth.yaw + 0.05});
  const auto f = fresh.match(pts, {truth.x + 0.3, truth.y - 0.3, truth.yaw + 0.05});
  ASSERT_TRUE(r.has_value());
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(r->pose.x, f->pose.x);
  EXPECT_EQ(r->pose.y, f->pose.y);
  EXPECT_EQ(r->pose.yaw, f->pose.yaw);
  EXPECT_EQ(r->score, f->score);
  EXPECT_EQ(reused.scoreAt(pts, truth), fresh.scoreAt(pts, truth));
}

}  // namespace
}  // namespace usard::slam
