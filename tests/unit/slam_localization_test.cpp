// Localisation on a fixed map: relocalising from a rough start pose, never
// changing the map, "lost" when the scans stop fitting, found again, and
// no relocalisation where the map looks the same in two places; and a
// restarted mission's mapping on from the map it saved.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <optional>

#include "slam_test_world.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/front_end.hpp"

namespace usard::slam {
namespace {

using testing::corridorWorld;
using testing::mapOf;
using testing::roomWorld;
using testing::scanFrom;

constexpr double kOneDegree = std::numbers::pi / 180.0;

LogOddsGrid roomMap() {
  return mapOf(roomWorld(), {{0, 0, 0}, {3, 1, 1.0}, {-3, -1, -1.0}, {-3, 2, 2.5}, {4, -2, -2.0}});
}

/// A straight drive through the room, 10 cm and 1 degree per scan.
std::vector<Pose2D> drive(int n) {
  std::vector<Pose2D> p;
  for (int i = 0; i < n; ++i) p.push_back({-3.0 + 0.1 * i, -1.5 + 0.02 * i, 0.2 + i * kOneDegree});
  return p;
}

TEST(MultiResolutionMap, CoarseLevelsOfALoadedMapKeepEveryWall) {
  const LogOddsGrid fine = roomMap();
  const MultiResolutionMap pyramid = MultiResolutionMap::fromFinest(fine, 3);
  ASSERT_EQ(pyramid.levels(), 3);
  EXPECT_EQ(pyramid.level(0).knownCells(), fine.knownCells());
  for (int k = 1; k < 3; ++k) {
    const LogOddsGrid& coarse = pyramid.level(k);
    EXPECT_NEAR(coarse.resolution(), 0.05 * (1 << k), 1e-12);
    // Every occupied fine cell lies in an occupied coarse cell.
    const CellBox b = fine.bounds();
    std::size_t occupied = 0, covered = 0;
    for (int y = b.min.y; y <= b.max.y; ++y) {
      for (int x = b.min.x; x <= b.max.x; ++x) {
        if (fine.logOdds({x, y}) <= 0.0F) continue;
        ++occupied;
        const Eigen::Vector2d world{x * fine.resolution(), y * fine.resolution()};
        if (coarse.logOdds(coarse.cellOf(world)) > 0.0F) ++covered;
      }
    }
    ASSERT_GT(occupied, 100U);
    EXPECT_EQ(covered, occupied) << "level " << k;
  }
}

TEST(Localization, RelocalisesFromARoughStartAndTracksWithoutChangingTheMap) {
  const auto world = roomWorld();
  const LogOddsGrid map = roomMap();
  FrontEndOptions o;
  ScanMatchingFrontEnd front_end(o);
  const auto path = drive(20);
  // 0.8 m and 25 degrees off: far outside Gauss-Newton's basin.
  front_end.useFixedMap(map, {path[0].x + 0.6, path[0].y - 0.5, path[0].yaw + 25 * kOneDegree});
  EXPECT_TRUE(front_end.localizationOnly());
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kRelocalizing);
  const std::size_t known_before = front_end.map(0).knownCells();
  for (std::size_t i = 0; i < path.size(); ++i) {
    const auto pts = scanFrom(world, path[i]);
    // Odometry: the true motion from the previous estimate.
    const std::optional<Pose2D> prediction =
        i == 0 ? std::nullopt : std::optional(compose(front_end.pose(), between(path[i - 1], path[i])));
    const FrontEndResult r = front_end.addScan(pts, prediction);
    EXPECT_TRUE(r.matched) << "scan " << i;
    EXPECT_FALSE(r.map_updated);
    EXPECT_NEAR(r.pose.pose.x, path[i].x, 0.03) << "scan " << i;
    EXPECT_NEAR(r.pose.pose.y, path[i].y, 0.03) << "scan " << i;
    EXPECT_NEAR(r.pose.pose.yaw, path[i].yaw, 0.5 * kOneDegree) << "scan " << i;
    if (i >= 1) {
      EXPECT_EQ(front_end.localizationState(), LocalizationState::kTracking) << "scan " << i;
    }
  }
  EXPECT_EQ(front_end.map(0).knownCells(), known_before) << "localisation never writes the map";
}

TEST(Localization, ReportsLostWhenScansStopFittingAndRecovers) {
  const auto world = roomWorld();
  // A 3 m x 2.4 m closet around the robot that the map does not have.
  const std::vector<testing::Segment> elsewhere{
      {{-4, -2.6}, {-1, -2.6}}, {{-1, -2.6}, {-1, -0.2}}, {{-1, -0.2}, {-4, -0.2}}, {{-4, -0.2}, {-4, -2.6}}};
  FrontEndOptions o;
  o.lost_after_scans = 4;
  ScanMatchingFrontEnd front_end(o);
  const auto path = drive(30);
  front_end.useFixedMap(roomMap(), path[0]);
  const auto step = [&](std::size_t i, const std::vector<testing::Segment>& seen) {
    const std::optional<Pose2D> prediction =
        i == 0 ? std::nullopt : std::optional(compose(front_end.pose(), between(path[i - 1], path[i])));
    return front_end.addScan(scanFrom(seen, path[i]), prediction);
  };
  for (std::size_t i = 0; i < 5; ++i) (void)step(i, world);
  ASSERT_EQ(front_end.localizationState(), LocalizationState::kTracking);
  // The scanner sees something the map does not have (a collapsed room, a
  // robot carried elsewhere): poor matches, then "lost" after four in a row.
  for (std::size_t i = 5; i < 8; ++i) {
    EXPECT_FALSE(step(i, elsewhere).matched) << "scan " << i;
    EXPECT_EQ(front_end.localizationState(), LocalizationState::kTracking) << "not lost after one poor scan";
  }
  (void)step(8, elsewhere);
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kLost);
  // Dead reckoning meanwhile; then the room again: found within two scans.
  for (std::size_t i = 9; i < 12; ++i) (void)step(i, world);
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kTracking);
  EXPECT_NEAR(front_end.pose().x, path[11].x, 0.03);
  EXPECT_NEAR(front_end.pose().y, path[11].y, 0.03);
}

TEST(Localization, RefusesToRelocaliseWhereTheMapLooksTheSameInTwoPlaces) {
  const auto world = corridorWorld();
  const LogOddsGrid map = mapOf(world, {{-10, 0, 0}, {-5, 0, 0}, {0, 0, 0}, {5, 0, 0}, {10, 0, 0}});
  FrontEndOptions o;
  ScanMatchingFrontEnd front_end(o);
  front_end.useFixedMap(map, {1.0, 0.2, 0.1});
  for (int i = 0; i < 4; ++i) {
    const FrontEndResult r = front_end.addScan(scanFrom(world, {0.5 + 0.1 * i, 0.0, 0.0}), std::nullopt);
    EXPECT_FALSE(r.matched);
  }
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kRelocalizing);
}

TEST(ResumedMapping, ARestartRelocalisesOnTheSavedMapFromItsGuessesThenMapsOnWithoutChangingItBefore) {
  const auto world = roomWorld();
  // What the mission had mapped before the restart: the room's left half.
  const LogOddsGrid saved = mapOf(world, {{-3, -1, -1.0}, {-3, 2, 2.5}, {-4, 0, 0.5}});
  FrontEndOptions o;
  ScanMatchingFrontEnd front_end(o);
  const auto path = drive(25);
  // The pose the mission saved is 0.5 m and 15 degrees off where the robot
  // is now (it was pushed); the mission's start is elsewhere entirely.
  const std::array<Pose2D, 2> guesses{Pose2D{path[0].x + 0.4, path[0].y + 0.3, path[0].yaw - 15 * kOneDegree},
                                      Pose2D{0, 0, 0}};
  front_end.resumeMapping(saved, guesses);
  EXPECT_TRUE(front_end.resuming());
  EXPECT_FALSE(front_end.localizationOnly());
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kRelocalizing);
  const std::size_t known_before = front_end.map(0).knownCells();
  EXPECT_EQ(known_before, saved.knownCells());
  // The filter's prediction is a reset one (the origin), as a restart has.
  FrontEndResult first = front_end.addScan(scanFrom(world, path[0]), Pose2D{0, 0, 0});
  EXPECT_TRUE(first.matched);
  EXPECT_FALSE(first.map_updated) << "nothing is mapped from a pose found once";
  EXPECT_TRUE(front_end.resuming());
  EXPECT_EQ(front_end.map(0).knownCells(), known_before);
  EXPECT_NEAR(first.pose.pose.x, path[0].x, 0.03);
  EXPECT_NEAR(first.pose.pose.y, path[0].y, 0.03);
  // The second find agrees with the first moved by the odometry: found.
  const FrontEndResult second =
      front_end.addScan(scanFrom(world, path[1]), compose(front_end.pose(), between(path[0], path[1])));
  EXPECT_TRUE(second.matched);
  EXPECT_FALSE(front_end.resuming());
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kMapping);
  EXPECT_TRUE(second.map_updated) << "the scan that relocalised is the first one mapped";
  EXPECT_NEAR(second.pose.pose.x, path[1].x, 0.03);
  EXPECT_NEAR(second.pose.pose.y, path[1].y, 0.03);
  EXPECT_NEAR(second.pose.pose.yaw, path[1].yaw, 0.5 * kOneDegree);
  // Mapping on: the pose tracks, and the map grows from the saved one.
  for (std::size_t i = 2; i < path.size(); ++i) {
    const FrontEndResult r =
        front_end.addScan(scanFrom(world, path[i]), compose(front_end.pose(), between(path[i - 1], path[i])));
    EXPECT_TRUE(r.matched) << "scan " << i;
    EXPECT_NEAR(r.pose.pose.x, path[i].x, 0.03) << "scan " << i;
    EXPECT_NEAR(r.pose.pose.y, path[i].y, 0.03) << "scan " << i;
  }
  EXPECT_GT(front_end.map(0).knownCells(), known_before);
}

TEST(ResumedMapping, WithSubmapsTheSavedMapIsTheFirstSubmapAndItsOriginIsTheFirstPoseMappedFromIt) {
  const auto world = roomWorld();
  const LogOddsGrid saved = mapOf(world, {{-3, -1, -1.0}, {-3, 2, 2.5}});
  FrontEndOptions o;
  o.submap_scans = 3;
  o.update_distance_m = 0.05;  // every scan of the drive is mapped
  ScanMatchingFrontEnd front_end(o);
  const auto path = drive(12);
  const std::array<Pose2D, 1> guesses{path[0]};
  front_end.resumeMapping(saved, guesses);
  std::optional<Pose2D> first_mapped;
  std::vector<std::shared_ptr<const Submap>> finished;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const std::optional<Pose2D> prediction =
        i == 0 ? std::optional(path[0]) : std::optional(compose(front_end.pose(), between(path[i - 1], path[i])));
    const FrontEndResult r = front_end.addScan(scanFrom(world, path[i]), prediction);
    if (r.map_updated && !first_mapped) first_mapped = r.pose.pose;
    for (auto& s : front_end.takeFinishedSubmaps()) finished.push_back(std::move(s));
  }
  ASSERT_TRUE(first_mapped.has_value());
  ASSERT_FALSE(finished.empty());
  const Submap& prior = *finished.front();
  EXPECT_EQ(prior.origin.x, first_mapped->x);
  EXPECT_EQ(prior.origin.y, first_mapped->y);
  EXPECT_EQ(prior.scans, 2 * o.submap_scans);
  // It holds the saved map and what was mapped into it since.
  EXPECT_GT(prior.map.level(0).knownCells(), saved.knownCells());
  if (finished.size() > 1) {
    EXPECT_LT(finished[1]->map.level(0).knownCells(), prior.map.level(0).knownCells());
  }
}

TEST(ResumedMapping, AFrontEndWithItsOwnMatchingMapMatchesOnTheSavedMapAfterTheFirstSubmapIsFinished) {
  const auto world = roomWorld();
  const LogOddsGrid saved = mapOf(world, {{-3, -1, -1.0}, {-3, 2, 2.5}});
  FrontEndOptions o;
  o.submap_scans = 3;
  o.matching_scans = 10;
  o.update_distance_m = 0.05;
  ScanMatchingFrontEnd front_end(o);
  const auto path = drive(12);
  const std::array<Pose2D, 1> guesses{path[0]};
  front_end.resumeMapping(saved, guesses);
  std::size_t finished = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const std::optional<Pose2D> prediction =
        i == 0 ? std::optional(path[0]) : std::optional(compose(front_end.pose(), between(path[i - 1], path[i])));
    (void)front_end.addScan(scanFrom(world, path[i]), prediction);
    for (const auto& s : front_end.takeFinishedSubmaps()) {
      EXPECT_EQ(s->scans, 2 * o.submap_scans) << "the loop-closure submaps keep their size";
      ++finished;
    }
  }
  ASSERT_GE(finished, 1U);
  // The submap that held the saved map is finished; the matching map still has it.
  EXPECT_GE(front_end.map(0).knownCells(), saved.knownCells());
  const double err = std::hypot(front_end.pose().x - path.back().x, front_end.pose().y - path.back().y);
  EXPECT_LT(err, 0.05);
}

TEST(ResumedMapping, ScansOfAnotherPlaceNeverRelocaliseAndMapNothing) {
  const auto world = roomWorld();
  const LogOddsGrid saved = mapOf(world, {{0, 0, 0}, {3, 1, 1.0}, {-3, -1, -1.0}});
  const std::vector<testing::Segment> elsewhere{
      {{-4, -2.6}, {-1, -2.6}}, {{-1, -2.6}, {-1, -0.2}}, {{-1, -0.2}, {-4, -0.2}}, {{-4, -0.2}, {-4, -2.6}}};
  FrontEndOptions o;
  ScanMatchingFrontEnd front_end(o);
  const std::array<Pose2D, 1> guesses{Pose2D{-2.5, -1.4, 0.0}};
  front_end.resumeMapping(saved, guesses);
  const std::size_t known = front_end.map(0).knownCells();
  for (int i = 0; i < 6; ++i) {
    const FrontEndResult r = front_end.addScan(scanFrom(elsewhere, {-2.5, -1.4, 0.0}), std::nullopt);
    EXPECT_FALSE(r.map_updated);
  }
  EXPECT_TRUE(front_end.resuming());
  EXPECT_EQ(front_end.localizationState(), LocalizationState::kRelocalizing);
  EXPECT_EQ(front_end.map(0).knownCells(), known);
}

TEST(BranchAndBound, ReportsARunnerUpWhereTheMapRepeatsItself) {
  BranchAndBoundOptions o;
  o.linear_window_m = 1.5;
  o.angular_window_rad = 5 * kOneDegree;
  o.min_score = 0.3;
  o.ambiguity_radius_m = 0.5;
  o.ambiguity_floor = 0.5;
  const auto corridor = corridorWorld();
  const BranchAndBoundMatcher in_corridor(mapOf(corridor, {{-5, 0, 0}, {0, 0, 0}, {5, 0, 0}}), o);
  const auto along = in_corridor.match(scanFrom(corridor, {0.2, 0.1, 0.0}), {0.0, 0.0, 0.0});
  ASSERT_TRUE(along.has_value());
  EXPECT_GT(along->runner_up_score, 0.95 * along->score) << "a shifted pose fits the corridor as well";
  const auto room = roomWorld();
  const BranchAndBoundMatcher in_room(roomMap(), o);
  const auto fixed = in_room.match(scanFrom(room, {0.2, 0.1, 0.05}), {0.0, 0.0, 0.0});
  ASSERT_TRUE(fixed.has_value());
  EXPECT_NEAR(fixed->pose.x, 0.2, 0.06);
  EXPECT_LT(fixed->runner_up_score, 0.8 * fixed->score) << "the room has one place that fits";
}

}  // namespace
}  // namespace usard::slam
