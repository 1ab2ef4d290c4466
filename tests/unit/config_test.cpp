#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <unistd.h>

#include "usard/daemon/config.hpp"
#include "usard/daemon/map_export.hpp"
#include "usard/testing/files.hpp"

namespace usard::daemon {
namespace {

std::string simYaml() {
  return usard::testing::readWholeFile(usard::testing::sourcePath("config/sim.yaml"));
}

/// Replaces the first line that starts with `prefix` (after indentation).
std::string editLine(const std::string& text, const std::string& prefix, const std::string& replacement) {
  std::istringstream in(text);
  std::ostringstream out;
  std::string line;
  bool done = false;
  while (std::getline(in, line)) {
    const auto start = line.find_first_not_of(' ');
    if (!done && start != std::string::npos && line.compare(start, prefix.size(), prefix) == 0) {
      out << line.substr(0, start) << replacement << "\n";
      done = true;
    } else {
      out << line << "\n";
    }
  }
  EXPECT_TRUE(done) << "no line starts with " << prefix;
  return out.str();
}

int lineOf(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const auto start = line.find_first_not_of(' ');
    if (start != std::string::npos && line.compare(start, prefix.size(), prefix) == 0) return n;
  }
  return -1;
}

std::vector<ConfigIssue> issuesOf(const std::string& text) {
  // Named as if in config/, so the scenario path in sim.yaml resolves.
  auto r = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  EXPECT_FALSE(r.has_value()) << "expected the config to be rejected";
  return r ? std::vector<ConfigIssue>{} : r.error();
}

TEST(Config, EveryShippedConfigLoads) {
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(usard::testing::sourcePath("config").string())) {
    if (entry.path().extension() != ".yaml") continue;
    // Not a daemon config: RobotDescription.TheShippedFileIsTheBuiltInDescription loads it.
    if (entry.path().filename() == "robot-description.yaml") continue;
    ++files;
    auto r = loadConfigFile(entry.path().string());
    std::string why;
    if (!r)
      for (const auto& i : r.error()) why += i.format() + "\n";
    EXPECT_TRUE(r.has_value()) << entry.path() << ":\n" << why;
  }
  EXPECT_GE(files, 3) << "sim.yaml, robot.yaml and bench.yaml must exist";
}

TEST(Config, SimYamlHasTheDefaultRates) {
  auto r = loadConfigText(simYaml(), usard::testing::sourcePath("config/sim.yaml").string());
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->mode, RunMode::kSimulated);
  EXPECT_EQ(r->laser.rate_hz, 40);
  EXPECT_EQ(r->visual_camera.rate_hz, 15);
  EXPECT_NEAR(r->thermal_camera.rate_hz, 8.7, 1e-9);
  EXPECT_EQ(r->imu.rate_hz, 100);
  EXPECT_EQ(r->wheel_encoders.rate_hz, 50);
}

TEST(Config, RealTimeMergingOfASimulationNeedsAPacedClock) {
  auto lockstep = loadConfigText(simYaml(), usard::testing::sourcePath("config/sim.yaml").string());
  ASSERT_TRUE(lockstep.has_value());
  EXPECT_FALSE(lockstep->simulation.real_time_merge) << "a simulation is deterministic unless asked";
  auto real_time = loadConfigText(editLine(simYaml(), "speed:", "speed: 1\n  merge: real_time"),
                                  usard::testing::sourcePath("config/sim.yaml").string());
  ASSERT_TRUE(real_time.has_value());
  EXPECT_TRUE(real_time->simulation.real_time_merge);
  const auto issues = issuesOf(editLine(simYaml(), "speed:", "speed: 0\n  merge: real_time"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "simulation.merge");
  EXPECT_NE(issues[0].message.find("paced clock"), std::string::npos) << issues[0].message;
  const auto unknown = issuesOf(editLine(simYaml(), "speed:", "speed: 1\n  merge: sometimes"));
  ASSERT_EQ(unknown.size(), 1U);
  EXPECT_EQ(unknown[0].key, "simulation.merge");
}

TEST(Config, UnknownKeyIsNamedWithItsLine) {
  const std::string text = editLine(simYaml(), "beams:", "beamz: 1081");
  const auto issues = issuesOf(text);
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.beamz");
  EXPECT_EQ(issues[0].line, lineOf(text, "beamz:"));
  EXPECT_NE(issues[0].message.find("unknown key"), std::string::npos);
  EXPECT_NE(issues[0].message.find("beams"), std::string::npos) << "lists the allowed keys";
  EXPECT_EQ(issues[0].format().rfind(
                usard::testing::sourcePath("config/test.yaml:").string() + std::to_string(issues[0].line) + ":", 0),
            0U);
}

TEST(Config, WrongTypeIsAnError) {
  const std::string text = editLine(simYaml(), "rate_hz: 40", "rate_hz: fast");
  const auto issues = issuesOf(text);
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.rate_hz");
  EXPECT_EQ(issues[0].line, lineOf(text, "rate_hz: fast"));
  EXPECT_NE(issues[0].message.find("expected a number in [1, 100] Hz"), std::string::npos) << issues[0].message;
}

TEST(Config, OutOfRangeNamesTheAllowedRange) {
  const std::string text = editLine(simYaml(), "rate_hz: 100", "rate_hz: 5000");
  const auto issues = issuesOf(text);
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.imu.rate_hz");
  EXPECT_EQ(issues[0].line, lineOf(text, "rate_hz: 5000"));
  EXPECT_NE(issues[0].message.find("out of range [1, 1000] Hz"), std::string::npos) << issues[0].message;
}

TEST(Config, IntegerFieldRejectsFractions) {
  const auto issues = issuesOf(editLine(simYaml(), "width: 640", "width: 640.5"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.visual_camera.width");
  EXPECT_NE(issues[0].message.find("integer"), std::string::npos);
}

TEST(Config, MissingRequiredKey) {
  const auto issues = issuesOf(editLine(simYaml(), "id: imu0", "# no id"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.imu.id");
  EXPECT_NE(issues[0].message.find("missing required key"), std::string::npos);
  EXPECT_GT(issues[0].line, 0) << "points at the section that lacks it";
}

TEST(Config, MissingVersion) {
  const auto issues = issuesOf(editLine(simYaml(), "version:", "# version"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "version");
}

TEST(Config, UnsupportedVersion) {
  const auto issues = issuesOf(editLine(simYaml(), "version:", "version: 2"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "version");
  EXPECT_EQ(issues[0].line, lineOf(simYaml(), "version:"));
  EXPECT_NE(issues[0].message.find("this build reads version 1"), std::string::npos);
}

TEST(Config, EnumValueNotInTheList) {
  const auto issues = issuesOf(editLine(simYaml(), "backend: sim", "backend: lidar9000"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.backend");
  EXPECT_NE(issues[0].message.find("hokuyo-serial"), std::string::npos) << "lists the allowed values";
}

TEST(Config, YamlSyntaxErrorHasALine) {
  const auto issues = issuesOf("version: 1\nmode: sim\ndevices: [unclosed\n");
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_GT(issues[0].line, 0);
  EXPECT_NE(issues[0].message.find("YAML syntax error"), std::string::npos);
}

TEST(Config, EmptyAndNonMappingDocuments) {
  EXPECT_NE(issuesOf("").at(0).message.find("empty"), std::string::npos);
  EXPECT_NE(issuesOf("- a\n- b\n").at(0).message.find("mapping"), std::string::npos);
  const auto scalar_section = issuesOf("version: 1\nmode: sim\nsimulation: {}\ndevices: 7\n");
  ASSERT_FALSE(scalar_section.empty());
  EXPECT_EQ(scalar_section[0].key, "devices");
  EXPECT_NE(scalar_section[0].message.find("mapping"), std::string::npos);
  EXPECT_EQ(scalar_section[0].line, 4);
}

TEST(Config, KeyWithoutValue) {
  const auto issues = issuesOf(editLine(simYaml(), "seed:", "seed:"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "simulation.seed");
  EXPECT_NE(issues[0].message.find("no value"), std::string::npos);
}

TEST(Config, ContradictoryValues) {
  const auto issues = issuesOf(editLine(simYaml(), "min_celsius:", "min_celsius: 45"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "detection.thermal.min_celsius");
  EXPECT_NE(issues[0].message.find("below max_celsius"), std::string::npos);
}

TEST(Config, HardwareBackendNeedsRealModeAndAnEndpoint) {
  const std::string text = editLine(simYaml(), "backend: sim", "backend: hokuyo-serial");
  const auto issues = issuesOf(text);
  ASSERT_EQ(issues.size(), 2U);
  EXPECT_EQ(issues[0].key, "devices.laser.endpoint");
  EXPECT_EQ(issues[1].key, "devices");
  EXPECT_NE(issues[1].message.find("mode 'real'"), std::string::npos);
}

TEST(Config, DriverOptionsAndRequiredDevicesAreReadAndChecked) {
  std::string text = editLine(simYaml(), "mode: sim", "mode: real");
  text = editLine(text, "speed:", "speed: 1");
  text = editLine(text, "duration_s:", "duration_s: 0");
  text = editLine(text, "backend: sim", "backend: hokuyo-serial");
  text = editLine(text, "id: laser0",
                  "id: laser0\n    endpoint: /dev/serial/by-id/usb-Hokuyo\n    required: true\n    scip:\n"
                  "      measurement: ME\n      first_step: 100\n      last_step: 900\n      cluster: 2\n"
                  "      time_sync_round_trips: 0");
  text = editLine(text, "id: wheels0",
                  "id: wheels0\n    canopen:\n      left_node: 5\n      right_node: 6\n      left_sign: -1\n"
                  "      right_sign: 1\n      heartbeat_ms: 50");
  text = editLine(text, "id: imu0", "id: imu0\n    xsens:\n      baud: 115200\n      magnetic_field_ut_per_unit: 48");
  auto r = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(r.has_value()) << (r ? "" : r.error().front().key + ": " + r.error().front().message);
  EXPECT_TRUE(r->laser.required);
  EXPECT_FALSE(r->imu.required);
  EXPECT_EQ(r->laser.scip.measurement, "ME");
  EXPECT_EQ(r->laser.scip.first_step, 100);
  EXPECT_EQ(r->laser.scip.last_step, 900);
  EXPECT_EQ(r->laser.scip.cluster, 2);
  EXPECT_EQ(r->laser.scip.time_sync_round_trips, 0);
  EXPECT_EQ(r->wheel_encoders.canopen.left_node, 5);
  EXPECT_EQ(r->wheel_encoders.canopen.left_sign, -1);
  EXPECT_EQ(r->wheel_encoders.canopen.heartbeat_ms, 50);
  EXPECT_EQ(r->imu.xsens.baud, 115200);
  EXPECT_DOUBLE_EQ(r->imu.xsens.magnetic_field_ut_per_unit, 48);

  auto issues = issuesOf(editLine(text, "measurement: ME", "measurement: GD"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.scip.measurement");
  issues = issuesOf(editLine(text, "first_step: 100", "first_step: 950"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.scip.first_step");
  issues = issuesOf(editLine(text, "right_node: 6", "right_node: 5"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.wheel_encoders.canopen.right_node");
  issues = issuesOf(editLine(text, "left_sign: -1", "left_sign: 0"));
  ASSERT_EQ(issues.size(), 1U);
  issues = issuesOf(editLine(text, "cluster: 2", "clusters: 2"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.scip.clusters");
}

TEST(Config, SimulatedBackendTakesNoEndpoint) {
  const auto issues = issuesOf(editLine(simYaml(), "id: laser0", "id: laser0\n    endpoint: /dev/ttyACM0"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "devices.laser.endpoint");
}

TEST(Config, DuplicateDeviceIds) {
  const auto issues = issuesOf(editLine(simYaml(), "id: imu0", "id: laser0"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_NE(issues[0].message.find("used twice"), std::string::npos);
}

TEST(Config, RealModeRefusesSimulationSpeed) {
  std::string robot = usard::testing::readWholeFile(usard::testing::sourcePath("config/robot.yaml"));
  robot += "simulation:\n  speed: 0\n";
  const auto issues = issuesOf(robot);
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "simulation.speed");
}

TEST(Config, ReportsEveryProblemNotJustTheFirst) {
  std::string text = editLine(simYaml(), "rate_hz: 40", "rate_hz: -1");
  text = editLine(text, "width: 640", "width: big");
  text = editLine(text, "queue: 128", "qeueu: 128");
  EXPECT_EQ(issuesOf(text).size(), 3U);
}

TEST(Config, MissingFile) {
  auto r = loadConfigFile("/nonexistent/usard.yaml");
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().at(0).format().find("cannot open"), std::string::npos);
}

TEST(Config, AMissingScenarioNamesTheResolvedPathAndTheLine) {
  std::string text = usard::testing::readWholeFile(usard::testing::sourcePath("config/sim-room.yaml"));
  const std::string key = "scenario: scenarios/room.yaml";
  const auto at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, key.size(), "scenario: scenarios/no-such-room.yaml");
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  auto r = loadConfigText(text, "/etc/usard/site.yaml");
  ASSERT_FALSE(r.has_value());
  const std::string message = r.error().at(0).format();
  EXPECT_NE(message.find("'/etc/usard/scenarios/no-such-room.yaml'"), std::string::npos) << message;
  EXPECT_NE(message.find("site.yaml:" + std::to_string(line) + ":"), std::string::npos) << message;
  EXPECT_NE(message.find("simulation.scenario"), std::string::npos) << message;
}

TEST(Config, LocalizationNeedsAMapThatLoads) {
  auto issues = issuesOf(editLine(simYaml(), "mode: mapping", "mode: localization"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "slam.map_file");
  EXPECT_NE(issues[0].message.find("needs the map_file"), std::string::npos);
  issues = issuesOf(editLine(simYaml(), "mode: mapping", "mode: localization\n  map_file: /nonexistent/map.yaml"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "slam.map_file");
  EXPECT_NE(issues[0].message.find("/nonexistent/map.yaml"), std::string::npos);
}

TEST(Config, LocalizationLoadsTheSavedMapAndStartPose) {
  const auto dir = std::filesystem::temp_directory_path() / ("usard-config-map-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  slam::LogOddsGrid grid(slam::LogOddsGridOptions{});
  for (int x = -20; x <= 20; ++x) grid.setLogOdds({x, 10}, 4.0F);
  for (int x = -20; x <= 20; ++x) grid.setLogOdds({x, 0}, -4.0F);
  ASSERT_TRUE(writeMapServerPair(grid, (dir / "map").string()));
  const std::string text = editLine(simYaml(), "mode: mapping",
                                    "mode: localization\n  map_file: " + (dir / "map.yaml").string() +
                                        "\n  start_position: [1.5, -2.0]\n  start_yaw_deg: 90");
  auto c = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(c.has_value()) << (c ? "" : c.error()[0].message);
  EXPECT_TRUE(c->slam.localization_only);
  ASSERT_NE(c->slam.map, nullptr);
  EXPECT_EQ(c->slam.map->knownCells(), 82U);
  EXPECT_DOUBLE_EQ(c->slam.start_x_m, 1.5);
  EXPECT_DOUBLE_EQ(c->slam.start_y_m, -2.0);
  EXPECT_DOUBLE_EQ(c->slam.start_yaw_deg, 90.0);
  std::filesystem::remove_all(dir);
}

TEST(Config, PeopleDetectorLoadsItsModelAndRejectsBadOnes) {
  // The shipped sim.yaml: OpenCV's 64x128 model on the auto backend.
  auto c = loadConfigText(simYaml(), usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(c.has_value()) << (c ? "" : c.error()[0].message);
  const PeopleDetectionConfig& people = c->detection.people;
  EXPECT_TRUE(people.enabled);
  EXPECT_EQ(people.backend, detection::HogBackend::kAuto);
  ASSERT_NE(people.loaded, nullptr);
  EXPECT_EQ(people.loaded->parameters.window, cv::Size(64, 128));
  EXPECT_DOUBLE_EQ(people.max_rate_hz, 5.0);

  auto issues = issuesOf(editLine(simYaml(), "backend: auto", "backend: gpu"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "detection.people.backend");

  issues = issuesOf(editLine(simYaml(), "model: default", "model: /nonexistent/person.yml"));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "detection.people.model");
  EXPECT_NE(issues[0].message.find("/nonexistent/person.yml"), std::string::npos);

  // A model file that is not a model: the parser's reason, with the path.
  const auto dir = std::filesystem::temp_directory_path() / ("usard-config-hog-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "bad.yml") << "%YAML:1.0\n---\nwinSize: [ 64, 128 ]\nSVMDetector: [ 1.0, .nan ]\n";
  issues = issuesOf(editLine(simYaml(), "model: default", "model: " + (dir / "bad.yml").string()));
  ASSERT_EQ(issues.size(), 1U);
  EXPECT_EQ(issues[0].key, "detection.people.model");
  EXPECT_NE(issues[0].message.find("bad.yml"), std::string::npos);

  // A model usar-train-hog wrote (here: OpenCV's, with a calibration) loads
  // with its calibration.
  detection::HogModel trained = detection::HogModel::openCvDaimlerPeople();
  trained.calibration = detection::PlattCalibration{-2.0, 0.5};
  std::ofstream(dir / "trained.yml") << detection::serializeHogModel(trained);
  c = loadConfigText(editLine(simYaml(), "model: default", "model: " + (dir / "trained.yml").string()),
                     usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(c.has_value()) << (c ? "" : c.error()[0].message);
  ASSERT_NE(c->detection.people.loaded, nullptr);
  EXPECT_EQ(c->detection.people.loaded->parameters.window, cv::Size(48, 96));
  ASSERT_TRUE(c->detection.people.loaded->calibration.has_value());
  EXPECT_DOUBLE_EQ(c->detection.people.loaded->calibration->a, -2.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace usard::daemon

namespace usard::daemon {
namespace {

bool hasConfigIssue(const std::vector<ConfigIssue>& issues, const std::string& key, const std::string& words) {
  return std::any_of(issues.begin(), issues.end(), [&](const ConfigIssue& i) {
    return i.key == key && i.message.find(words) != std::string::npos && i.line > 0;
  });
}

std::string describeConfigIssues(const std::vector<ConfigIssue>& issues) {
  std::string s;
  for (const auto& i : issues) s += i.format() + "\n";
  return s;
}

TEST(ConfigRobotDescription, TheLaserOffsetAndTheCamerasComeFromTheDescription) {
  const auto c = loadConfigFile(usard::testing::sourcePath("config/sim.yaml").string());
  ASSERT_TRUE(c.has_value()) << describeConfigIssues(c.error());
  EXPECT_EQ(c->robot_description_file, "robot-description.yaml");
  EXPECT_EQ(c->robot->source_file, usard::testing::sourcePath("config/robot-description.yaml").string());
  const Pose2D laser = c->laserInRobot();
  EXPECT_DOUBLE_EQ(laser.x, 0.2);
  EXPECT_DOUBLE_EQ(laser.y, 0.0);
  EXPECT_DOUBLE_EQ(laser.yaw, 0.0);
  EXPECT_EQ(c->robot->visual_camera.model.width, c->visual_camera.width);

  // A simulated config that names none gets the built-in description.
  std::string text = simYaml();
  const std::string key = "robot_description: robot-description.yaml\n";
  const auto at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.erase(at, key.size());
  const auto built_in = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(built_in.has_value()) << describeConfigIssues(built_in.error());
  EXPECT_TRUE(built_in->robot->source_file.empty());
  EXPECT_DOUBLE_EQ(built_in->laserInRobot().x, 0.2);
}

TEST(ConfigRobotDescription, AMissingOrBadDescriptionNamesTheKeyAndItsLine) {
  auto issues = issuesOf(editLine(simYaml(), "robot_description:", "robot_description: robots/none.yaml"));
  EXPECT_TRUE(hasConfigIssue(issues, "robot_description", "no robot description at")) << describeConfigIssues(issues);
  EXPECT_TRUE(hasConfigIssue(issues, "robot_description", "robots/none.yaml")) << describeConfigIssues(issues);

  const auto dir = std::filesystem::temp_directory_path() / ("usard-config-robot-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "bad-robot.yaml") << "version: 1\nlaser: {position: [0.2, 0.0]}\n";
  std::string text = editLine(simYaml(), "robot_description:", "robot_description: bad-robot.yaml");
  text = editLine(text,
                  "scenario:", "scenario: " + usard::testing::sourcePath("config/scenarios/office-loop.yaml").string());
  const auto r = loadConfigText(text, (dir / "usard.yaml").string());
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(hasConfigIssue(r.error(), "robot_description", "not usable")) << describeConfigIssues(r.error());
  EXPECT_TRUE(hasConfigIssue(r.error(), "laser.position", "3 numbers")) << describeConfigIssues(r.error());
  std::filesystem::remove_all(dir);
}

TEST(ConfigRobotDescription, RealModeNeedsTheRobotsOwnDescription) {
  std::string text = usard::testing::readWholeFile(usard::testing::sourcePath("config/robot.yaml"));
  const std::string key = "robot_description: robot-description.yaml\n";
  const auto at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.erase(at, key.size());
  const auto issues = issuesOf(text);
  EXPECT_TRUE(std::any_of(issues.begin(), issues.end(), [](const ConfigIssue& i) {
    return i.key == "robot_description" && i.message == "missing required key";
  })) << describeConfigIssues(issues);
}

TEST(ConfigRobotDescription, TheLaserMountIsNoLongerInSlam) {
  const auto issues =
      issuesOf(editLine(simYaml(), "resolution_m:", "resolution_m: 0.05\n  laser_position: [0.2, 0.0]"));
  ASSERT_EQ(issues.size(), 1U) << describeConfigIssues(issues);
  EXPECT_TRUE(hasConfigIssue(issues, "slam.laser_position", "robot description")) << describeConfigIssues(issues);
}

TEST(ConfigRobotDescription, ACameraOfAnotherSizeThanItsDeviceIsRefused) {
  const auto issues = issuesOf(editLine(simYaml(), "width: 640", "width: 320"));
  ASSERT_EQ(issues.size(), 1U) << describeConfigIssues(issues);
  EXPECT_TRUE(hasConfigIssue(issues, "devices.visual_camera.width", "streams 320x480")) << describeConfigIssues(issues);
}

TEST(ConfigWorldModel, TheSectionIsReadAndChecked) {
  std::string text = simYaml() + "world_model:\n  person_box_height_m: 0.9\n  thermal_miss_probability: 0.5\n";
  const auto c = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(c.has_value()) << describeConfigIssues(c.error());
  EXPECT_TRUE(c->world_model.enabled);
  EXPECT_DOUBLE_EQ(c->world_model.person_box_height_m, 0.9);
  EXPECT_DOUBLE_EQ(c->world_model.thermal_miss_probability, 0.5);
  EXPECT_DOUBLE_EQ(c->world_model.visual_miss_probability, 0.85) << "the default";
  const auto issues = issuesOf(simYaml() + "world_model:\n  visual_miss_probability: 1.0\n  gate: 3\n");
  EXPECT_TRUE(hasConfigIssue(issues, "world_model.visual_miss_probability", "out of range"))
      << describeConfigIssues(issues);
  EXPECT_TRUE(hasConfigIssue(issues, "world_model.gate", "unknown key")) << describeConfigIssues(issues);
}

}  // namespace
TEST(ConfigOutputs, TheAnchorAndThePoiHeaderAreReadAndChecked) {
  std::string text = simYaml();
  const auto at = text.find("outputs:\n");
  ASSERT_NE(at, std::string::npos);
  text.insert(at + 9, "  team: Hector\n  anchor: {latitude_deg: 49.87, longitude_deg: 8.65, heading_deg: 30}\n");
  const auto c = loadConfigText(text, usard::testing::sourcePath("config/test.yaml").string());
  ASSERT_TRUE(c.has_value()) << describeConfigIssues(c.error());
  EXPECT_EQ(c->outputs.team, "Hector");
  EXPECT_TRUE(c->outputs.has_anchor);
  EXPECT_DOUBLE_EQ(c->outputs.anchor_latitude_deg, 49.87);
  EXPECT_DOUBLE_EQ(c->outputs.anchor_heading_deg, 30.0);
  std::string bad = simYaml();
  bad.insert(bad.find("outputs:\n") + 9, "  anchor: {latitude_deg: 88, heading_deg: 0}\n");
  const auto issues = issuesOf(bad);
  EXPECT_TRUE(hasConfigIssue(issues, "outputs.anchor.latitude_deg", "out of range")) << describeConfigIssues(issues);
  EXPECT_TRUE(hasConfigIssue(issues, "outputs.anchor.longitude_deg", "")) << "a missing key is named";
}

}  // namespace usard::daemon
