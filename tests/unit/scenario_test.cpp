#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/testing/files.hpp"

namespace usard::hal::sim {
namespace {

std::string roomYaml() {
  return usard::testing::readWholeFile(usard::testing::sourcePath("config/scenarios/room.yaml"));
}

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

std::vector<schema::Issue> issuesOf(const std::string& text) {
  auto r = loadScenarioText(text, "s.yaml");
  EXPECT_FALSE(r.has_value());
  return r ? std::vector<schema::Issue>{} : r.error();
}

TEST(Scenario, ShippedScenariosLoad) {
  for (const char* name : {"room", "corridor"}) {
    auto r = loadScenarioFile(usard::testing::sourcePath("config/scenarios/").string() + name + ".yaml");
    std::string why;
    if (!r)
      for (const auto& i : r.error()) why += i.format() + "\n";
    ASSERT_TRUE(r.has_value()) << why;
    EXPECT_EQ(r->name, name);
    EXPECT_GE(r->walls.size(), 4U);
  }
}

TEST(Scenario, RoomContents) {
  auto r = loadScenarioText(roomYaml(), "room.yaml");
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->furniture.size(), 2U);
  EXPECT_EQ(r->walls[2].material, Material::kGlass);
  EXPECT_EQ(r->robot.waypoints.size(), 4U);
  EXPECT_TRUE(r->robot.closed);
  EXPECT_EQ(r->robot.limits.laps, 2);
  EXPECT_DOUBLE_EQ(r->robot.start.x, 1.2);
  EXPECT_NEAR(r->robot.start.yaw, 0.0, 1e-12) << "defaults to facing the second waypoint";
}

TEST(Scenario, UnknownKeyWithLine) {
  const auto issues = issuesOf(replace(roomYaml(), "laps: 2", "lapz: 2"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "robot.path.lapz");
  EXPECT_GT(issues[0].line, 0);
}

TEST(Scenario, UnknownMaterial) {
  const auto issues = issuesOf(replace(roomYaml(), "material: glass", "material: cheese"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "world.walls[2].material");
  EXPECT_NE(issues[0].message.find("plaster"), std::string::npos);
}

TEST(Scenario, BadPoint) {
  const auto issues = issuesOf(replace(roomYaml(), "from: [0, 0]", "from: [0]"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "world.walls[0].from");
  EXPECT_NE(issues[0].message.find("[x, y]"), std::string::npos);
}

TEST(Scenario, ZeroLengthWall) {
  const auto issues = issuesOf(replace(roomYaml(), "to: [6, 0]", "to: [0, 0]"));
  ASSERT_GE(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "world.walls[0]");
}

TEST(Scenario, InsideOutFurniture) {
  const auto issues =
      issuesOf(replace(roomYaml(), "min: [2.4, 2.0], max: [3.6, 2.8]", "min: [3.6, 2.0], max: [2.4, 2.8]"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "world.furniture[0]");
}

TEST(Scenario, TooFewWaypoints) {
  const auto issues = issuesOf(replace(roomYaml(), "[[1.2, 1.2], [4.6, 1.2], [4.6, 3.8], [1.2, 3.8]]", "[[1.2, 1.2]]"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "robot.path.waypoints");
}

TEST(Scenario, PathThroughAWallOrFurniture) {
  const auto wall = issuesOf(replace(roomYaml(), "[4.6, 1.2], [4.6, 3.8]", "[7.0, 1.2], [4.6, 3.8]"));
  ASSERT_FALSE(wall.empty());
  EXPECT_NE(wall[0].message.find("world.walls[1]"), std::string::npos) << wall[0].format();
  const auto desk = issuesOf(replace(roomYaml(), "[4.6, 3.8], [1.2, 3.8]", "[4.6, 3.8], [1.2, 1.5]"));
  ASSERT_FALSE(desk.empty());
  EXPECT_NE(desk[0].message.find("desk"), std::string::npos) << desk[0].format();
}

TEST(Scenario, VersionAndRequiredSections) {
  EXPECT_EQ(issuesOf(replace(roomYaml(), "version: 1", "version: 3")).at(0).key, "version");
  const auto missing = issuesOf("version: 1\nname: x\n");
  ASSERT_EQ(missing.size(), 2U);
  EXPECT_EQ(missing[0].key, "world");
  EXPECT_EQ(missing[1].key, "robot");
}

TEST(Scenario, SensorFaults) {
  std::string text = roomYaml() +
                     "sensors:\n"
                     "  laser:\n"
                     "    faults:\n"
                     "      - {mode: off, at_s: 10, duration_s: 5}\n"
                     "      - {mode: intermittent, per_hour: 20, duration_s: 2, drop_probability: 0.3}\n"
                     "  imu:\n"
                     "    faults: [{mode: stuck, at_s: 3, duration_s: 1}]\n";
  auto r = loadScenarioText(text, "room.yaml");
  ASSERT_TRUE(r.has_value()) << r.error().at(0).format();
  ASSERT_EQ(r->faults["laser"].size(), 2U);
  EXPECT_EQ(r->faults["laser"][0].mode, FaultMode::kOff);
  EXPECT_EQ(*r->faults["laser"][0].at_s, 10.0);
  EXPECT_EQ(r->faults["laser"][1].per_hour, 20.0);
  EXPECT_EQ(r->faults["imu"][0].mode, FaultMode::kStuck);

  const auto both =
      issuesOf(roomYaml() + "sensors:\n  laser:\n    faults: [{mode: off, at_s: 1, per_hour: 2, duration_s: 1}]\n");
  ASSERT_EQ(both.size(), 1U);
  EXPECT_EQ(both[0].key, "sensors.laser.faults[0]");
  const auto mode = issuesOf(roomYaml() + "sensors:\n  laser:\n    faults: [{mode: wobbly, at_s: 1, duration_s: 1}]\n");
  ASSERT_EQ(mode.size(), 1U);
  EXPECT_EQ(mode[0].key, "sensors.laser.faults[0].mode");
  EXPECT_EQ(issuesOf(roomYaml() + "sensors:\n  lidar: {}\n").at(0).key, "sensors.lidar");
}

TEST(ScenarioWorld, RaysHitTheRoomAndTheRobotDrivesTheLoop) {
  auto r = loadScenarioText(roomYaml(), "room.yaml");
  ASSERT_TRUE(r.has_value());
  const SimWorld world = *SimWorld::fromScenario(*r, std::chrono::seconds(120));
  // From (1.2, 1.2): the south wall 1.2 m down, the west wall 1.2 m left,
  // and the desk's west face 1.2 m to the east along y = 2.4.
  EXPECT_NEAR(world.castRay({1.2, 1.2}, -std::numbers::pi / 2, 30), 1.2, 1e-9);
  EXPECT_NEAR(world.castRay({1.2, 1.2}, std::numbers::pi, 30), 1.2, 1e-9);
  EXPECT_NEAR(world.castRay({1.2, 2.4}, 0.0, 30), 1.2, 1e-9);
  const RobotMotion start = world.robotAt(TimePoint{});
  EXPECT_NEAR(start.pose.x, 1.2, 1e-9);
  EXPECT_NEAR(start.pose.y, 1.2, 1e-9);
  // Two laps of 12 m at up to 0.5 m/s: well within 120 s, ending at the start.
  const RobotMotion end = world.robotAt(timeFromNanos(119'000'000'000));
  EXPECT_NEAR(end.pose.x, 1.2, 0.2);
  EXPECT_NEAR(end.pose.y, 1.2, 0.2);
  EXPECT_EQ(end.speed_m_s, 0.0);
  const RobotMotion mid = world.robotAt(timeFromNanos(10'000'000'000));
  EXPECT_GT(mid.speed_m_s, 0.1);
}

}  // namespace
}  // namespace usard::hal::sim
