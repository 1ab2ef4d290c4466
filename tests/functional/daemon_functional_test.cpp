// The daemon as a user runs it: a separate process on the shipped
// config/sim.yaml, queried with usarctl, stopped with usarctl or a signal.

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

#include "daemon_process.hpp"
#include "usard/testing/files.hpp"
#include "usard/tools/mission_outputs.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;

// How long a simulated mission at --speed 0 may take: under ASan this
// machine needs 45-52 s of the 60 s for some of them.
constexpr auto kMissionWait = kSanitizedBuild ? std::chrono::seconds(150) : std::chrono::seconds(60);

/// config/sim.yaml with its scenario path made absolute, for copies elsewhere.
std::string simYamlText() {
  std::string text = shippedConfigText("config/sim.yaml");
  const std::string from = "scenario: scenarios/";
  const auto pos = text.find(from);
  if (pos != std::string::npos) {
    text.replace(pos, from.size(), "scenario: " + sourcePath("config/scenarios/").string());
  }
  return text;
}

/// Checks the stream health the issue asks for: every device within 10% of
/// its configured rate, nothing lost to a full queue.
void expectHealthyStreams(const nlohmann::json& status) {
  const auto& devices = status.at("devices");
  for (const char* name : {"laser", "visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(devices.contains(name));
    const auto& d = devices.at(name);
    EXPECT_EQ(d.at("state"), "streaming");
    EXPECT_EQ(d.at("errors").get<std::uint64_t>(), 0U);
    const double configured = d.at("configured_rate_hz").get<double>();
    const double measured = d.at("rate_hz").get<double>();
    EXPECT_GT(measured, 0.0);
    if (!kRealTimeCapable) continue;
    EXPECT_NEAR(measured, configured, 0.1 * configured) << "measured " << measured << " Hz";
    EXPECT_EQ(d.at("overflows").get<std::uint64_t>(), 0U);
    EXPECT_EQ(d.at("queue").at("overflows").get<std::uint64_t>(), 0U);
    EXPECT_LT(d.at("last_sample_age_s").get<double>(), 1.0);
  }
  if (!kRealTimeCapable) {
    std::cout << "[   NOTE   ] sanitizer build: rates and overflows at speed 1 not asserted (the release build does)\n";
    return;
  }
  EXPECT_EQ(status.at("overflows_total").get<std::uint64_t>(), 0U);
}

nlohmann::json statusViaUsarctl(const DaemonProcess& d) {
  const CommandResult r = d.usarctl({"--json", "status"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const auto reply = nlohmann::json::parse(r.out, nullptr, false);
  EXPECT_FALSE(reply.is_discarded()) << r.out;
  EXPECT_TRUE(reply.value("ok", false));
  return reply.value("result", nlohmann::json::object());
}

bool anyDeviceStalled(const nlohmann::json& status) {
  if (!status.contains("devices")) return false;
  for (const auto& [name, device] : status.at("devices").items()) {
    if (device.value("state", "") == "stalled") return true;
  }
  return false;
}

/// The status for expectHealthyStreams. A sanitizer build on a loaded CI
/// machine can starve a simulated device for more than the half-second stall
/// limit; there a stall must clear within 3 s (a dead device stays stalled).
/// The release build takes the first reply.
nlohmann::json streamingStatus(const DaemonProcess& d) {
  nlohmann::json status = statusViaUsarctl(d);
  for (int attempt = 0; !kRealTimeCapable && attempt < 10 && anyDeviceStalled(status); ++attempt) {
    std::cout << "[   NOTE   ] sanitizer build: a device reported stalled, asking again\n";
    std::this_thread::sleep_for(300ms);
    status = statusViaUsarctl(d);
  }
  return status;
}

TEST(DaemonFunctional, StreamsAtConfiguredRatesThenShutsDownOnRequest) {
  DaemonProcess d({});
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(3s);  // past the 2 s rate window
  const nlohmann::json status = streamingStatus(d);
  expectHealthyStreams(status);
  EXPECT_EQ(status.at("mode"), "sim");
  EXPECT_GT(status.at("fusion").at("laser_scans").get<int>(), kRealTimeCapable ? 80 : 0);

  const auto start = std::chrono::steady_clock::now();
  const CommandResult shut = d.usarctl({"shutdown"});
  EXPECT_EQ(shut.exit_code, 0) << shut.err;
  const auto rc = d.waitExit(5s);
  ASSERT_TRUE(rc.has_value()) << "usard did not exit after shutdown";
  EXPECT_EQ(*rc, 0) << d.stderrText();
  EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
  for (const char* f : {"trajectory.csv", "victims.json", "hazmats.json", "status.json"}) {
    EXPECT_TRUE(std::filesystem::exists(d.outputs() + "/" + f)) << f;
  }
  EXPECT_FALSE(std::filesystem::exists(d.socketPath())) << "the socket is removed on exit";
}

TEST(DaemonFunctional, SigtermSavesOutputsAndExitsZeroWithinTwoSeconds) {
  DaemonProcess d({});
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(3s);
  expectHealthyStreams(streamingStatus(d));
  const auto start = std::chrono::steady_clock::now();
  d.sendSignal(SIGTERM);
  const auto rc = d.waitExit(5s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << d.stderrText();
  EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
  const std::string csv = readWholeFile(d.outputs() + "/trajectory.csv");
  EXPECT_EQ(csv.rfind("time_s,x_m,y_m,yaw_rad,var_x,cov_xy,cov_x_yaw,var_y,cov_y_yaw,var_yaw\n", 0), 0U);
  {
    // Every row carries the EKF's covariance: positive variances.
    std::istringstream rows_in(csv.substr(csv.find('\n') + 1));
    std::string row;
    int checked = 0;
    while (std::getline(rows_in, row) && checked < 20) {
      double f[10];
      ASSERT_EQ(std::sscanf(row.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &f[0], &f[1], &f[2], &f[3], &f[4],
                            &f[5], &f[6], &f[7], &f[8], &f[9]),
                10)
          << row;
      EXPECT_GT(f[4], 0.0) << row;
      EXPECT_GT(f[7], 0.0) << row;
      EXPECT_GT(f[9], 0.0) << row;
      ++checked;
    }
  }
  // 10 poses per simulated second (outputs.trajectory_rate_hz), up to the
  // last pose saved; a sanitizer build simulates less in the same wall time.
  const auto rows = std::count(csv.begin(), csv.end(), '\n') - 1;
  ASSERT_GT(rows, kRealTimeCapable ? 25 : 5) << csv;
  const auto last_line_start = csv.rfind('\n', csv.size() - 2) + 1;
  const double last_time_s = std::stod(csv.substr(last_line_start));
  EXPECT_NEAR(static_cast<double>(rows), last_time_s * 10.0, 2.0) << "about 10 poses per simulated second";
  EXPECT_NE(d.stderrText().find("SIGTERM"), std::string::npos);
}

TEST(DaemonFunctional, SigintAlsoStopsCleanly) {
  DaemonProcess d({});
  ASSERT_TRUE(d.waitForSocket(10s));
  d.sendSignal(SIGINT);
  const auto rc = d.waitExit(3s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0);
}

TEST(DaemonFunctional, MissionEndStopsTheDaemonByItself) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "5"}));
  const auto rc = d.waitExit(30s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << d.stderrText();
  EXPECT_NE(d.stderrText().find("mission complete"), std::string::npos);
  const auto status = nlohmann::json::parse(readWholeFile(d.outputs() + "/status.json"));
  EXPECT_TRUE(status.at("mission_complete").get<bool>());
  EXPECT_EQ(status.at("fusion").at("laser_scans"), 200);  // 40 Hz x 5 s
  EXPECT_EQ(status.at("fusion").at("imu_samples"), 500);
  EXPECT_EQ(status.at("fusion").at("wheel_samples"), 250);
  EXPECT_EQ(status.at("overflows_total"), 0);
  // The people detector ran on the visual camera at its 5 Hz cap (by sample
  // time: the same frames every run), on the backend that auto found.
  const auto& detection = status.at("detection");
  // 15 Hz x 5 s and the frame at 0 (75 periods of 1/15 s fall just short of
  // 5 s); 1 Hz under a sanitizer (DaemonProcess::CameraRates): 0 to 4 s.
  EXPECT_EQ(detection.at("visual_frames"), kSanitizedBuild ? 5 : 76);
  const auto& people = detection.at("people");
  // (Off under a sanitizer: see DaemonProcess.)
  ASSERT_EQ(people.at("enabled").get<bool>(), !kSanitizedBuild);
  if (kSanitizedBuild) return;
  EXPECT_EQ(people.at("frames"), 26);
  EXPECT_EQ(people.at("errors"), 0);
  EXPECT_EQ(people.at("backend_requested"), "auto");
  if (people.at("backend") == "cpu") {
    EXPECT_TRUE(people.at("fallback_reason").is_string()) << "auto fell back to the CPU: the status says why";
  } else {
    EXPECT_EQ(people.at("backend"), "cuda");
    EXPECT_TRUE(people.at("fallback_reason").is_null());
  }
}

/// RMSE of the daemon's trajectory.csv against the simulator's truth.json
/// in `outputs`, after a rigid fit.
double ateAgainstTruth(const std::string& outputs) {
  const auto truth = tools::compareWithTruth(outputs);
  EXPECT_TRUE(truth.has_value()) << outputs;
  if (!truth) return INFINITY;
  EXPECT_GT(truth->pairs, 150U);
  return truth->ate.rmse_m;
}

TEST(DaemonFunctional, RunsAScenarioFileToTheEnd) {
  DaemonProcess::Options options = DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "20"});
  options.config = sourcePath("config/sim-room.yaml").string();
  DaemonProcess d(options);
  const auto rc = d.waitExit(kMissionWait);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 0) << d.stderrText();
  const auto status = nlohmann::json::parse(readWholeFile(d.outputs() + "/status.json"));
  EXPECT_EQ(status.at("fusion").at("laser_scans"), 800);
  EXPECT_GT(status.at("distance_travelled_m").get<double>(), 7.0) << "the robot drove the room's loop";
  EXPECT_LT(status.at("fusion").at("nearest_obstacle_m").get<double>(), 3.0);
  // SLAM and the EKF kept track: the trajectory against the simulator's
  // truth, after a rigid fit, and the map the daemon built.
  EXPECT_EQ(status.at("slam").at("localization"), "tracking");
  EXPECT_TRUE(status.at("map").at("built").get<bool>());
  for (const char* f : {"map.pgm", "map.yaml", "map.png", "map.tif"}) {
    EXPECT_TRUE(std::filesystem::exists(d.outputs() + "/" + f)) << f;
  }
  EXPECT_LT(ateAgainstTruth(d.outputs()), 0.05) << "ATE against truth.json";
}

TEST(DaemonFunctional, TheSameScenarioAndSeedGiveTheSameTrajectoryAndMap) {
  // SLAM, loop closure (its thread in lockstep with fusion in a
  // simulation) and the EKF included.
  std::string trajectories[2], maps[2];
  for (int run = 0; run < 2; ++run) {
    DaemonProcess::Options options =
        DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "20", "--seed", "7"});
    options.config = sourcePath("config/sim-room.yaml").string();
    DaemonProcess d(options);
    ASSERT_EQ(d.waitExit(kMissionWait), std::optional<int>(0)) << d.stderrText();
    const auto status = nlohmann::json::parse(readWholeFile(d.outputs() + "/status.json"));
    EXPECT_GT(status.at("slam").at("loop_closure").at("optimizations").get<int>(), 0);
    // 15 Hz for 20 s; 1 Hz under a sanitizer (DaemonProcess::CameraRates).
    const auto frames = status.at("detection").at("visual_frames").get<int>();
    if (kSanitizedBuild) {
      EXPECT_LE(frames, 21);
    } else {
      EXPECT_GE(frames, 300);
    }
    trajectories[run] = readWholeFile(d.outputs() + "/trajectory.csv");
    maps[run] = readWholeFile(d.outputs() + "/map.pgm");
  }
  EXPECT_GT(trajectories[0].size(), 1000U);
  EXPECT_TRUE(trajectories[0] == trajectories[1]) << "trajectory.csv differs between two runs";
  EXPECT_TRUE(maps[0] == maps[1]) << "map.pgm differs between two runs";
}

TEST(DaemonFunctional, LocalisesOnTheMapItSavedBeforeFromARoughStartPose) {
  // Mission 1 maps the room; mission 2 localises on that map, started
  // 30 cm and 8 degrees off, and must never change it.
  DaemonProcess::Options mapping = DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "20"});
  mapping.config = sourcePath("config/sim-room.yaml").string();
  DaemonProcess first(mapping);
  ASSERT_EQ(first.waitExit(kMissionWait), std::optional<int>(0)) << first.stderrText();
  const std::string map_yaml = first.outputs() + "/map.yaml";
  ASSERT_TRUE(std::filesystem::exists(map_yaml));

  TempDir dir;
  std::string config = shippedConfigText("config/sim-room.yaml");
  const auto pos = config.find("scenario: scenarios/room.yaml");
  ASSERT_NE(pos, std::string::npos);
  config.replace(pos, 29, "scenario: " + sourcePath("config/scenarios/room.yaml").string());
  const auto slam = config.find("slam:\n");
  ASSERT_NE(slam, std::string::npos);
  config.insert(slam + 6, "  mode: localization\n  map_file: " + map_yaml +
                              "\n  start_position: [0.3, -0.2]\n  start_yaw_deg: 8\n");
  std::ofstream(dir.path() + "/localize.yaml") << config;
  DaemonProcess::Options localizing = DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "20"});
  localizing.config = dir.path() + "/localize.yaml";
  DaemonProcess second(localizing);
  ASSERT_EQ(second.waitExit(kMissionWait), std::optional<int>(0)) << second.stderrText();
  const auto status = nlohmann::json::parse(readWholeFile(second.outputs() + "/status.json"));
  EXPECT_TRUE(status.at("slam").at("localization_only").get<bool>());
  EXPECT_EQ(status.at("slam").at("localization"), "tracking");
  EXPECT_EQ(status.at("map").at("updates"), 0) << "localisation never writes the map";
  EXPECT_FALSE(status.at("slam").at("loop_closure").at("enabled").get<bool>());
  EXPECT_LT(ateAgainstTruth(second.outputs()), 0.05) << "ATE against truth.json";
}

TEST(DaemonFunctional, ALaserThatGoesOffShowsStalledAndTheRestCarriesOn) {
  TempDir dir;
  std::string scenario = readWholeFile(sourcePath("config/scenarios/room.yaml"));
  // The laser goes off; the IMU sticks (the wheels alone carry the pose).
  scenario +=
      "sensors:\n  laser:\n    faults: [{mode: off, at_s: 1.0, duration_s: 600}]\n"
      "  imu:\n    faults: [{mode: stuck, at_s: 1.0, duration_s: 600}]\n";
  std::ofstream(dir.path() + "/room-faulty.yaml") << scenario;
  std::string config = shippedConfigText("config/sim-room.yaml");
  const auto pos = config.find("scenario: scenarios/room.yaml");
  ASSERT_NE(pos, std::string::npos);
  config.replace(pos, 29, "scenario: room-faulty.yaml");
  std::ofstream(dir.path() + "/sim.yaml") << config;
  DaemonProcess::Options options = DaemonProcess::Options::withArgs({"--duration", "0"});
  options.config = dir.path() + "/sim.yaml";
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(3s);
  // Fused time lags the clock under a sanitizer: wait until it is 2 s past
  // the fault (1 s) as well.
  nlohmann::json first = statusViaUsarctl(d);
  for (int i = 0; i < 100 && first.at("fusion").at("fused_until_s").get<double>() < 3.0; ++i) {
    std::this_thread::sleep_for(100ms);
    first = statusViaUsarctl(d);
  }
  const auto& laser = first.at("devices").at("laser");
  EXPECT_EQ(laser.at("state"), "stalled");
  EXPECT_EQ(laser.at("injected_fault"), "off");
  EXPECT_EQ(laser.at("rate_hz"), 0.0) << "a stalled device's rate falls to 0, not its last rate";
  EXPECT_EQ(first.at("devices").at("imu").at("state"), "streaming");
  EXPECT_EQ(first.at("slam").at("localization"), "dead-reckoning") << "no scans: SLAM does not say tracking";
  EXPECT_GT(first.at("slam").at("scan_age_s").get<double>(), 1.0)
      << "no scan since 1 s, fused until " << first.at("fusion").at("fused_until_s");
  ASSERT_TRUE(first.at("slam").at("suspect_inputs").at("imu").is_string()) << first.at("slam").dump();
  EXPECT_NE(first.at("slam").at("suspect_inputs").at("imu").get<std::string>().find("stuck"), std::string::npos);
  EXPECT_TRUE(first.at("slam").at("suspect_inputs").at("wheel_encoders").is_null());
  std::this_thread::sleep_for(1s);
  const auto second = statusViaUsarctl(d);
  EXPECT_GT(second.at("fusion").at("imu_samples").get<int>(),
            first.at("fusion").at("imu_samples").get<int>() + (kRealTimeCapable ? 50 : 0))
      << "fusion does not wait for the silent laser";
  EXPECT_EQ(second.at("fusion").at("laser_scans"), first.at("fusion").at("laser_scans"));
  const CommandResult human = d.usarctl({"status"});
  EXPECT_NE(human.out.find("degraded"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("fault: off (injected)"), std::string::npos) << "the formatted status names the fault\n"
                                                                        << human.out;
  EXPECT_NE(human.out.find("dead-reckoning"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("suspect: stuck"), std::string::npos) << "a detected fault is shown too\n" << human.out;
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(5s), 0);
  // The log said so when it happened, and the last word names what went wrong.
  const std::string log = d.stderrText();
  EXPECT_NE(log.find("laser: stalled"), std::string::npos) << log;
  EXPECT_NE(log.find("laser: injected fault 'off' begins"), std::string::npos) << log;
  EXPECT_NE(log.find("slam: tracking -> dead-reckoning"), std::string::npos) << log;
  EXPECT_NE(log.find("fusion: imu is suspect: stuck"), std::string::npos) << log;
  EXPECT_NE(log.find("during the mission: laser: injected 'off'"), std::string::npos) << log;
  EXPECT_EQ(log.find("nothing went wrong"), std::string::npos) << log;
  EXPECT_NE(log.find("shutting down (SIGTERM from pid"), std::string::npos) << log;
}

TEST(DaemonFunctional, AStuckImuDoesNotBendThePoseOrTheMapAndIsNamed) {
  // The case from the issue: the room, the IMU stuck from 8 s for 3 s, a
  // 30 s mission. It gave an ATE of 1.28 m and a second, rotated room.
  // Under a sanitizer 16 s (the fault and 5 s after it), cameras at 1 Hz:
  // each 30 s mission took 37 s of ASan there.
  const std::string duration = kSanitizedBuild ? "16" : "30";
  const auto mission = [&duration](const std::string& faults) {
    auto dir = std::make_unique<TempDir>();
    std::string scenario = readWholeFile(sourcePath("config/scenarios/room.yaml")) + faults;
    std::ofstream(dir->path() + "/room.yaml") << scenario;
    std::string config = camerasSlowedUnderSanitizer(shippedConfigText("config/sim-room.yaml"));
    config.replace(config.find("scenario: scenarios/room.yaml"), 29, "scenario: room.yaml");
    std::ofstream(dir->path() + "/sim.yaml") << config;
    const CommandResult run = runCommand({USARD_BIN, "--config", dir->path() + "/sim.yaml", "--outputs",
                                          dir->path() + "/out", "--speed", "0", "--duration", duration},
                                         kMissionWait);
    EXPECT_EQ(run.exit_code, 0) << run.err;
    return dir;
  };
  const auto clean = mission("");
  const auto stuck = mission("sensors:\n  imu:\n    faults: [{mode: stuck, at_s: 8, duration_s: 3}]\n");
  const std::string a = clean->path() + "/out/latest", b = stuck->path() + "/out/latest";
  const double ate_clean = ateAgainstTruth(a), ate_stuck = ateAgainstTruth(b);
  EXPECT_LT(ate_stuck, 2.0 * ate_clean + 0.05) << "fault-free " << ate_clean;
  const auto walls_clean = tools::occupiedMapCells(a), walls_stuck = tools::occupiedMapCells(b);
  ASSERT_TRUE(walls_clean && walls_stuck) << "both runs save a map";
  EXPECT_GT(*walls_clean, 100U);
  EXPECT_LT(static_cast<double>(*walls_stuck), 1.15 * static_cast<double>(*walls_clean))
      << "the map holds more wall than the fault-free one: a doubled room";
  // Named while it happened, and in the end-of-mission line.
  const auto status = nlohmann::json::parse(readWholeFile(b + "/status.json"));
  const auto& imu = status.at("slam").at("input_health").at("imu");
  EXPECT_GE(imu.at("suspicions").get<int>(), 1);
  ASSERT_TRUE(imu.at("first_suspect_s").is_number());
  EXPECT_GE(imu.at("first_suspect_s").get<double>(), 8.0);
  EXPECT_LT(imu.at("first_suspect_s").get<double>(), 8.5) << "found within half a second";
  EXPECT_TRUE(imu.at("trusted_again_s").is_number()) << "trusted again once its samples change";
  const auto clean_status = nlohmann::json::parse(readWholeFile(a + "/status.json"));
  const auto& clean_imu = clean_status.at("slam").at("input_health").at("imu");
  EXPECT_EQ(clean_imu.at("suspicions"), 0) << "a healthy IMU is never suspect";
}

TEST(DaemonFunctional, SameSeedSameResultsAsFastAsPossible) {
  // Under ASan a simulated second takes about 3 s of this machine (a 20 s
  // mission ran past 60 s in CI), so a sanitizer build runs 8 s missions
  // and waits longer.
  const std::string duration = kSanitizedBuild ? "8" : "20";
  const auto limit = kSanitizedBuild ? 120s : 60s;
  const auto options = [&duration](std::vector<std::string> more) {
    std::vector<std::string> args{"--speed", "0", "--duration", duration};
    args.insert(args.end(), more.begin(), more.end());
    DaemonProcess::Options o = DaemonProcess::Options::withArgs(std::move(args));
    return o;
  };
  std::string first;
  for (int run = 0; run < 2; ++run) {
    DaemonProcess d(options({}));
    const auto rc = d.waitExit(limit);
    ASSERT_TRUE(rc.has_value());
    ASSERT_EQ(*rc, 0) << d.stderrText();
    const std::string csv = readWholeFile(d.outputs() + "/trajectory.csv");
    ASSERT_GT(csv.size(), 1000U);
    if (run == 0)
      first = csv;
    else
      EXPECT_TRUE(csv == first) << "the trajectory differs between two runs with the same seed";
  }
  DaemonProcess other(options({"--seed", "43"}));
  ASSERT_TRUE(other.waitExit(limit).has_value());
  EXPECT_FALSE(readWholeFile(other.outputs() + "/trajectory.csv") == first) << "another seed gives other wheel slip";
}

TEST(DaemonFunctional, BadConfigExits78NamingKeyAndLine) {
  TempDir dir;
  const std::string bad = dir.path() + "/bad.yaml";
  std::string text = simYamlText();
  const auto pos = text.find("rate_hz: 40");
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, 11, "rate_hz: 400");
  const int line = static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(pos), '\n')) + 1;
  std::ofstream(bad) << text;

  const CommandResult run = runCommand({USARD_BIN, "--config", bad, "--outputs", dir.path()}, 10s);
  EXPECT_EQ(run.exit_code, 78);
  EXPECT_NE(run.err.find(bad + ":" + std::to_string(line) + ":"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("devices.laser.rate_hz"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("[1, 100] Hz"), std::string::npos) << run.err;

  const CommandResult check = runCommand({USARD_BIN, "--check-config", bad}, 10s);
  EXPECT_EQ(check.exit_code, 78);
  const CommandResult good = runCommand({USARD_BIN, "--check-config", sourcePath("config/robot.yaml").string()}, 10s);
  EXPECT_EQ(good.exit_code, 0) << good.err;
  EXPECT_NE(good.out.find("valid"), std::string::npos);
}

TEST(DaemonFunctional, TheRobotConfigWithNoDeviceAttachedRunsDegradedAndSaysWhy) {
  // config/robot.yaml drives every device for real and marks none required:
  // on a machine without them each is retried with backoff and reported.
  DaemonProcess::Options options;
  options.config = sourcePath("config/robot.yaml").string();
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(1500ms);
  const auto reply = d.request({{"cmd", "status"}});
  ASSERT_TRUE(reply.has_value());
  const auto& devices = reply->at("result").at("devices");
  const std::vector<std::pair<std::string, std::string>> expected{
      {"laser", "/dev/usard/hokuyo-0"},
      {"visual_camera", "/dev/v4l/by-id/usb-camera-video-index0"},
      {"thermal_camera", ""},  // libuvc: no board, or no USB at all
      {"imu", "/dev/usard/xsens-0"},
      {"wheel_encoders", "can0"}};
  for (const auto& [name, endpoint] : expected) {
    const auto& dev = devices.at(name);
    EXPECT_EQ(dev.at("state"), "error") << name << ": " << dev.dump();
    const std::string why = dev.at("last_error").get<std::string>();
    EXPECT_FALSE(why.empty()) << name;
    if (!endpoint.empty()) {
      EXPECT_NE(why.find(endpoint), std::string::npos) << name << ": " << why;
    }
  }
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0) << d.stderrText();
}

TEST(DaemonFunctional, RealModeRunsSimulatedDevicesOnTheMonotonicClock) {
  // A bench run: mode real, here with every device simulated.
  TempDir dir;
  std::string text = simYamlText();
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
           {"mode: sim", "mode: real"}, {"speed: 1.0", "speed: 1"}, {"duration_s: 225", "duration_s: 0"}}) {
    const auto pos = text.find(from);
    ASSERT_NE(pos, std::string::npos) << from;
    text.replace(pos, from.size(), to);
  }
  const std::string config = dir.path() + "/real.yaml";
  std::ofstream(config) << text;
  DaemonProcess::Options options;
  options.config = config;
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(3s);
  const auto status = streamingStatus(d);
  EXPECT_EQ(status.at("mode"), "real");
  EXPECT_FALSE(status.at("clock").at("simulated").get<bool>());
  expectHealthyStreams(status);
  const auto& fusion = status.at("fusion");
  const auto& late = fusion.at("late_by_input");
  EXPECT_EQ(late.at("detections").get<std::uint64_t>() + late.at("laser").get<std::uint64_t>() +
                late.at("imu").get<std::uint64_t>() + late.at("wheel_encoders").get<std::uint64_t>(),
            fusion.at("late_samples").get<std::uint64_t>());
  if (kRealTimeCapable) {
    // The sensors are stamped as they are read and never wait 100 ms. The
    // detection stage's results come a HOG run after their frame, and HOG
    // runs at a lower priority: on a loaded computer (CI runs two tests at
    // once) a few may miss even the 500 ms bound, but not many.
    EXPECT_EQ(late.at("laser"), 0) << fusion.dump();
    EXPECT_EQ(late.at("imu"), 0) << fusion.dump();
    EXPECT_EQ(late.at("wheel_encoders"), 0) << fusion.dump();
    EXPECT_LE(late.at("detections").get<std::uint64_t>() * 10, fusion.at("detection_batches").get<std::uint64_t>())
        << fusion.dump();
  }
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(5s), 0);
}

TEST(DaemonFunctional, UsarctlReportsADaemonThatIsNotRunning) {
  const CommandResult r = runCommand({USARCTL_BIN, "--socket", "/tmp/usard-test-nobody.sock", "status"}, 10s);
  EXPECT_EQ(r.exit_code, 69);
  EXPECT_NE(r.err.find("not running"), std::string::npos);
}

TEST(DaemonFunctional, UsarctlPrintsAHumanSummaryAndDistinctErrors) {
  DaemonProcess d({});
  ASSERT_TRUE(d.waitForSocket(10s));
  const CommandResult human = d.usarctl({"status"});
  EXPECT_EQ(human.exit_code, 0);
  for (const char* s :
       {"usard", "Pose:", "Devices:", "laser0", "camera0", "thermal0", "imu0", "wheels0", "streaming"}) {
    EXPECT_NE(human.out.find(s), std::string::npos) << s << " missing in:\n" << human.out;
  }
  const CommandResult victims = d.usarctl({"victims"});
  EXPECT_EQ(victims.exit_code, 0);
  EXPECT_NE(victims.out.find("victims"), std::string::npos) << victims.out;
  EXPECT_EQ(victims.out.find('{'), std::string::npos) << "a table, not raw JSON: " << victims.out;
  const CommandResult save = d.usarctl({"--json", "save"});
  EXPECT_EQ(save.exit_code, 0) << save.err;
  EXPECT_NE(save.out.find("trajectory.csv"), std::string::npos);
  const CommandResult bogus = d.usarctl({"bogus"});
  EXPECT_EQ(bogus.exit_code, 64) << "unknown subcommand is a usage error";
  EXPECT_NE(bogus.err.find("unknown command 'bogus'"), std::string::npos) << bogus.err;
  const CommandResult version = runCommand({USARCTL_BIN, "--version"}, 10s);
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_EQ(version.out.rfind("usarctl ", 0), 0U) << version.out;
  // pose: a line for people, in degrees; --json keeps the radians.
  const CommandResult pose = d.usarctl({"pose"});
  EXPECT_EQ(pose.exit_code, 0);
  EXPECT_NE(pose.out.find("yaw "), std::string::npos) << pose.out;
  EXPECT_NE(pose.out.find("°"), std::string::npos) << pose.out;
  EXPECT_EQ(pose.out.find("{"), std::string::npos) << "not raw JSON: " << pose.out;
  const CommandResult pose_json = d.usarctl({"--json", "pose"});
  EXPECT_TRUE(nlohmann::json::parse(pose_json.out)["result"].contains("yaw_rad"));
}

TEST(DaemonFunctional, AnOperatorConfirmsAndDiscardsObjectsWithUsarctlAndAVerdictIsFinal) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--speed", "0", "--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s));
  // office-loop: the first people and heat sources are in view at once.
  nlohmann::json victims;
  const auto deadline = std::chrono::steady_clock::now() + (kSanitizedBuild ? 120s : 60s);
  while (std::chrono::steady_clock::now() < deadline) {
    const auto reply = d.request({{"cmd", "victims"}});
    if (reply && reply->at("result").at("victims").size() >= 2) {
      victims = reply->at("result").at("victims");
      break;
    }
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_GE(victims.size(), 2U) << d.stderrText();
  const std::string first = std::to_string(victims[0].at("id").get<std::uint32_t>());
  const std::string second = std::to_string(victims[1].at("id").get<std::uint32_t>());
  const CommandResult table = d.usarctl({"victims"});
  EXPECT_EQ(table.exit_code, 0);
  for (const char* column : {"id", "state", "x_m", "y_m", "sigma_m", "conf", "visual", "thermal"}) {
    EXPECT_NE(table.out.find(column), std::string::npos) << column << " missing in:\n" << table.out;
  }
  const CommandResult confirmed = d.usarctl({"confirm", first});
  EXPECT_EQ(confirmed.exit_code, 0) << confirmed.err;
  EXPECT_NE(confirmed.out.find("confirmed"), std::string::npos) << confirmed.out;
  const CommandResult discarded = d.usarctl({"discard", second});
  EXPECT_EQ(discarded.exit_code, 0) << discarded.err;
  // A verdict is final; an unknown id and a missing one are told apart.
  const CommandResult again = d.usarctl({"discard", first});
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("object_frozen"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("already confirmed"), std::string::npos) << again.err;
  const CommandResult unknown = d.usarctl({"confirm", "4000000000"});
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.err.find("unknown_object"), std::string::npos) << unknown.err;
  EXPECT_EQ(d.usarctl({"confirm"}).exit_code, 64);
  EXPECT_EQ(d.usarctl({"confirm", "abc"}).exit_code, 64);
  const auto bad = d.request({{"cmd", "confirm"}, {"args", {{"id", "3"}}}});
  ASSERT_TRUE(bad.has_value());
  EXPECT_EQ(bad->at("error").at("code"), "bad_request") << bad->dump();
  // The snapshot shows the verdicts, and detections change them no more.
  const auto after = d.request({{"cmd", "victims"}});
  ASSERT_TRUE(after.has_value());
  std::map<std::string, std::string> state;
  for (const auto& v : after->at("result").at("victims")) {
    state[std::to_string(v.at("id").get<std::uint32_t>())] = v.at("state").get<std::string>();
  }
  EXPECT_EQ(state[first], "confirmed");
  EXPECT_EQ(state[second], "discarded");
  const CommandResult status = d.usarctl({"status"});
  EXPECT_NE(status.out.find("1 confirmed"), std::string::npos) << status.out;
  EXPECT_NE(status.out.find("Newest:"), std::string::npos) << status.out;
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(20s), 0);
}

TEST(DaemonFunctional, AFailedSaveIsReportedAndTheDaemonCarriesOn) {
  TempDir socket_dir;
  const std::string socket = socket_dir.path() + "/usard.sock";
  DaemonProcess d(DaemonProcess::Options::withArgs({"--socket", socket, "--duration", "0"}));
  const auto ask = [&](const std::vector<std::string>& args) {
    std::vector<std::string> argv{USARCTL_BIN, "--socket", socket};
    argv.insert(argv.end(), args.begin(), args.end());
    return runCommand(argv, 10s);
  };
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (ask({"status"}).exit_code != 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(50ms);
  // The run's folder becomes something it cannot write into (a pulled disk
  // remounted read-only looks alike): every file fails, and says so.
  const std::string run = std::filesystem::canonical(d.outputs()).string();
  std::filesystem::remove_all(run);
  { std::ofstream blocker(run); }
  const CommandResult save = ask({"save"});
  EXPECT_EQ(save.exit_code, 1) << "an error answer is exit code 1";
  EXPECT_NE(save.err.find("save_failed"), std::string::npos) << save.err;
  const CommandResult status = ask({"--json", "status"});
  ASSERT_EQ(status.exit_code, 0);
  const auto reply = nlohmann::json::parse(status.out);
  EXPECT_FALSE(reply["result"]["persistence"]["last_error"].get<std::string>().empty());
  EXPECT_EQ(reply["result"]["devices"]["laser"]["state"], "streaming") << "the pipeline carries on";
  // Once the path is free again, the daemon makes its folder anew and saves.
  std::filesystem::remove(run);
  EXPECT_EQ(ask({"save"}).exit_code, 0);
  EXPECT_TRUE(std::filesystem::exists(run + "/trajectory.csv"));
}

TEST(DaemonFunctional, ASecondDaemonDoesNotStealTheSocket) {
  DaemonProcess first({});
  ASSERT_TRUE(first.waitForSocket(10s));
  const CommandResult second = runCommand(
      {USARD_BIN, "--config", sourcePath("config/sim.yaml").string(), "--outputs", first.outputsRoot()}, 10s);
  EXPECT_NE(second.exit_code, 0);
  EXPECT_NE(second.err.find("another daemon"), std::string::npos) << second.err;
  EXPECT_TRUE(first.request({{"cmd", "status"}}).has_value()) << "the first daemon still answers";
}

TEST(DaemonFunctional, TellsSystemdReadyStatusAndWatchdog) {
  TempDir dir;
  const std::string notify_path = dir.path() + "/notify.sock";
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, notify_path.c_str(), sizeof(addr.sun_path) - 1);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  timeval tv{0, 200'000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);

  DaemonProcess d(DaemonProcess::Options::withEnv({{"NOTIFY_SOCKET", notify_path}, {"WATCHDOG_USEC", "400000"}}));
  bool ready = false, status = false;
  int watchdogs = 0;
  const auto deadline = std::chrono::steady_clock::now() + 8s;
  while (std::chrono::steady_clock::now() < deadline && !(ready && status && watchdogs >= 3)) {
    char buf[4096];
    const ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    const std::string msg(buf, static_cast<std::size_t>(n));
    if (msg.find("READY=1") != std::string::npos) {
      ready = true;
      EXPECT_TRUE(d.request({{"cmd", "status"}}).has_value()) << "READY=1 comes after the socket listens";
    }
    if (msg.rfind("STATUS=", 0) == 0) {
      status = true;
      EXPECT_NE(msg.find("pose="), std::string::npos) << msg;
    }
    if (msg.find("WATCHDOG=1") != std::string::npos) ++watchdogs;
  }
  ::close(fd);
  EXPECT_TRUE(ready);
  EXPECT_TRUE(status);
  EXPECT_GE(watchdogs, 3) << "about two pings per 0.4 s interval while fusion runs";
}

}  // namespace
}  // namespace usard::testing
