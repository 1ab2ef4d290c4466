// The robot description: the shipped file is the built-in description, a
// calibrated camera comes from its calibration file, every problem names
// its key and line, and the simulator renders from the description's mounts.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "usard/core/worldmodel/camera_calibration.hpp"
#include "usard/hal/robot_description.hpp"
#include "usard/hal/sim/renderer.hpp"
#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/testing/files.hpp"

namespace usard::hal {
namespace {

using usard::testing::readWholeFile;
using usard::testing::sourcePath;

constexpr double kDescriptionDeg = std::numbers::pi / 180.0;

void expectSameMount(const worldmodel::SensorMount& a, const worldmodel::SensorMount& b) {
  EXPECT_DOUBLE_EQ(a.x_m, b.x_m);
  EXPECT_DOUBLE_EQ(a.y_m, b.y_m);
  EXPECT_DOUBLE_EQ(a.z_m, b.z_m);
  EXPECT_DOUBLE_EQ(a.yaw_rad, b.yaw_rad);
  EXPECT_DOUBLE_EQ(a.pitch_rad, b.pitch_rad);
  EXPECT_DOUBLE_EQ(a.roll_rad, b.roll_rad);
}

void expectSameModel(const worldmodel::CameraModel& a, const worldmodel::CameraModel& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_DOUBLE_EQ(a.fx, b.fx);
  EXPECT_DOUBLE_EQ(a.fy, b.fy);
  EXPECT_DOUBLE_EQ(a.cx, b.cx);
  EXPECT_DOUBLE_EQ(a.cy, b.cy);
  EXPECT_EQ(a.distortion, b.distortion);
}

/// The issues of a description that must not load.
std::vector<schema::Issue> descriptionIssuesOf(const std::string& text, const std::string& file = "robot.yaml") {
  const auto r = parseRobotDescription(text, file);
  EXPECT_FALSE(r.has_value()) << text;
  return r ? std::vector<schema::Issue>{} : r.error();
}

bool hasDescriptionIssue(const std::vector<schema::Issue>& issues, const std::string& key, const std::string& words) {
  for (const auto& i : issues) {
    if (i.key == key && i.message.find(words) != std::string::npos && i.line > 0) return true;
  }
  return false;
}

std::string describeDescriptionIssues(const std::vector<schema::Issue>& issues) {
  std::string s;
  for (const auto& i : issues) s += i.format() + "\n";
  return s;
}

TEST(RobotDescription, TheShippedFileIsTheBuiltInDescription) {
  const auto shipped = loadRobotDescription(sourcePath("config/robot-description.yaml").string());
  ASSERT_TRUE(shipped.has_value()) << describeDescriptionIssues(shipped.error());
  const RobotDescription built_in = RobotDescription::builtIn();
  expectSameMount(shipped->laser, built_in.laser);
  expectSameMount(shipped->visual_camera.mount, built_in.visual_camera.mount);
  expectSameMount(shipped->thermal_camera.mount, built_in.thermal_camera.mount);
  expectSameModel(shipped->visual_camera.model, built_in.visual_camera.model);
  expectSameModel(shipped->thermal_camera.model, built_in.thermal_camera.model);
  EXPECT_NEAR(shipped->visual_camera.hfov_rad, 65 * kDescriptionDeg, 1e-12);
  EXPECT_NEAR(shipped->visual_camera.mount.pitch_rad, 5 * kDescriptionDeg, 1e-12) << "positive pitch looks down";
  EXPECT_TRUE(shipped->visual_camera.calibration_file.empty());
}

TEST(RobotDescription, ACalibratedCameraComesFromItsFileBesideTheDescription) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "usard-robot-description-test";
  std::filesystem::create_directories(dir / "calibration");
  std::filesystem::copy_file(sourcePath("config/calibration/visual-camera.example.yaml"),
                             dir / "calibration" / "visual.yaml", std::filesystem::copy_options::overwrite_existing);
  const std::string text = R"(version: 1
laser: {position: [0.1, -0.05, 0.3], yaw_deg: 90}
visual_camera:
  position: [0.15, 0.0, 0.62]
  pitch_deg: 10
  roll_deg: -2
  calibration: calibration/visual.yaml
thermal_camera: {position: [0.15, 0.06, 0.56], model: {width: 160, height: 120, hfov_deg: 57}}
)";
  std::ofstream(dir / "robot.yaml") << text;
  const auto d = loadRobotDescription((dir / "robot.yaml").string());
  ASSERT_TRUE(d.has_value()) << describeDescriptionIssues(d.error());
  const auto calibration =
      worldmodel::loadCameraCalibration(sourcePath("config/calibration/visual-camera.example.yaml").string());
  ASSERT_TRUE(calibration.has_value());
  expectSameModel(d->visual_camera.model, *calibration);
  EXPECT_EQ(d->visual_camera.calibration_file, (dir / "calibration" / "visual.yaml").string());
  EXPECT_NEAR(d->laser.yaw_rad, std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(d->laser.y_m, -0.05, 1e-12);
  EXPECT_NEAR(d->visual_camera.mount.roll_rad, -2 * kDescriptionDeg, 1e-12);
  std::filesystem::remove_all(dir);
}

TEST(RobotDescription, EveryProblemIsNamedWithItsKeyAndLine) {
  const auto issues = descriptionIssuesOf(R"(version: 1
laser: {position: [0.2, 0.0, 0.18], pitch_deg: 3}
visual_camera:
  position: [0.15, 0.0]
  model: {width: 640, height: 480, hfov_deg: 65}
  calibration: camera.yaml
thermal_camera:
  position: [0.15, 0.06, 0.56]
  model: {width: 160, hfov_deg: 200}
lidar: {}
)");
  const std::string all = describeDescriptionIssues(issues);
  EXPECT_TRUE(hasDescriptionIssue(issues, "laser", "scan plane must be horizontal")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "visual_camera.position", "expected a list of 3 numbers")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "visual_camera", "not both")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "visual_camera.calibration", "no calibration file")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "thermal_camera.model.height", "missing required key")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "thermal_camera.model.hfov_deg", "out of range")) << all;
  EXPECT_TRUE(hasDescriptionIssue(issues, "lidar", "unknown key")) << all;

  EXPECT_TRUE(
      hasDescriptionIssue(descriptionIssuesOf("version: 2\nlaser: {position: [0, 0, 0]}\n"), "version", "unsupported"))
      << all;
  const auto missing =
      descriptionIssuesOf("version: 1\nlaser: {position: [0, 0, 0.2]}\nthermal_camera: {position: [0, 0, 0]}\n");
  bool visual_missing = false, thermal_model_missing = false;
  for (const auto& i : missing) {
    visual_missing = visual_missing || (i.key == "visual_camera" && i.message == "missing required key");
    thermal_model_missing =
        thermal_model_missing || (i.key == "thermal_camera" && i.message.find("model") != std::string::npos);
  }
  EXPECT_TRUE(visual_missing) << describeDescriptionIssues(missing);
  EXPECT_TRUE(thermal_model_missing) << describeDescriptionIssues(missing);
  EXPECT_FALSE(descriptionIssuesOf("laser: [1, 2\n").empty()) << "a truncated file";
  EXPECT_FALSE(descriptionIssuesOf("").empty()) << "an empty file";
}

TEST(RobotDescription, ADeviceOrAFifoAsCalibrationIsRefusedNotRead) {
  // /dev/zero would never end: only a regular file is read.
  const auto issues = descriptionIssuesOf(R"(version: 1
laser: {position: [0.2, 0.0, 0.18]}
visual_camera: {position: [0.15, 0.0, 0.62], calibration: /dev/zero}
thermal_camera: {position: [0.15, 0.06, 0.56], model: {width: 160, height: 120, hfov_deg: 57}}
)");
  EXPECT_TRUE(hasDescriptionIssue(issues, "visual_camera.calibration", "no calibration file at '/dev/zero'"))
      << describeDescriptionIssues(issues);
}

TEST(RobotDescription, AScenarioNoLongerPlacesTheSensors) {
  std::string room = readWholeFile(sourcePath("config/scenarios/room.yaml"));
  const auto at = room.find("robot:\n");
  ASSERT_NE(at, std::string::npos);
  room.insert(at + 7, "  sensors:\n    laser: {position: [0.2, 0, 0.18]}\n");
  const auto r = sim::loadScenarioText(room, "room.yaml");
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(hasDescriptionIssue(r.error(), "robot.sensors", "robot description"))
      << describeDescriptionIssues(r.error());
}

TEST(RobotDescription, TheSimulatorRendersFromTheDescriptionsMounts) {
  const auto scenario = sim::loadScenarioFile(sourcePath("config/scenarios/room.yaml").string());
  ASSERT_TRUE(scenario.has_value());
  RobotDescription turned = RobotDescription::builtIn();
  turned.laser.yaw_rad = std::numbers::pi / 2;
  turned.laser.y_m = 0.1;
  turned.visual_camera.mount.z_m = 1.0;
  const auto world = sim::SimWorld::fromScenario(*scenario, std::chrono::seconds(1), turned);
  const auto plain = sim::SimWorld::fromScenario(*scenario, std::chrono::seconds(1));
  ASSERT_TRUE(world.has_value() && plain.has_value());
  const TimePoint t{};
  const Pose2D robot = world->robotAt(t).pose;
  // The laser's frame is the robot's turned left by 90 degrees.
  const Eigen::Isometry3d laser = world->sensorPose(t, world->sensors().laser);
  const Eigen::Vector3d forward = laser.rotation() * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(forward.y(), forward.x()), normalizeAngle(robot.yaw + std::numbers::pi / 2), 1e-9);
  EXPECT_NEAR(world->sensorPose(t, world->sensors().visual_camera).translation().z(), 1.0, 1e-9);
  EXPECT_NEAR(plain->sensorPose(t, plain->sensors().visual_camera).translation().z(), 0.62, 1e-9);
  // An ideal model renders with exactly the intrinsics its field of view gives.
  const auto& model = plain->description().visual_camera.model;
  const auto from_model = sim::CameraIntrinsics::fromModel(model, 640, 480);
  const auto from_fov = sim::CameraIntrinsics::fromHorizontalFov(640, 480, 65 * kDescriptionDeg);
  EXPECT_EQ(from_model.fx, from_fov.fx);
  EXPECT_EQ(from_model.fy, from_fov.fy);
  EXPECT_EQ(from_model.cx, from_fov.cx);
  EXPECT_EQ(from_model.cy, from_fov.cy);
  // Scaled to half the size: half the focal length and principal point.
  const auto half = sim::CameraIntrinsics::fromModel(model, 320, 240);
  EXPECT_FLOAT_EQ(half.fx, from_fov.fx / 2);
  EXPECT_FLOAT_EQ(half.cy, from_fov.cy / 2);
}

}  // namespace
}  // namespace usard::hal
