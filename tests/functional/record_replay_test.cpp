// usard --record and the replay backend, end to end: a simulated mission
// recorded and replayed gives the same samples and the same world model, and
// a public ROS1 bag replays through SLAM.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon_process.hpp"
#include "usard/testing/files.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;

const std::string kPublicBag = sourcePath("../shared/data/rosbag/laser_scan_matcher_demo.bag").string();
constexpr auto kRunTimeout = kSanitizedBuild ? 600s : 180s;

nlohmann::json statusOf(const std::string& outputs) {
  return nlohmann::json::parse(readWholeFile(outputs + "/status.json"));
}

/// config/sim.yaml on the dev-ward scenario, whose first victim is in the
/// thermal camera's view from the start, as a copy in `dir`; under a
/// sanitizer with the visual camera at 1 Hz (rendering and the people
/// detector under ASan took 89 s of this test at their configured rates).
/// The thermal camera keeps its rate: it finds the victim.
std::string configFor(const TempDir& dir) {
  std::string text = shippedConfigText("config/sim.yaml");
  if (kSanitizedBuild) text = withVisualCameraRate(text, 1.0);
  const std::string scenario = "scenario: scenarios/office-loop.yaml";
  const auto at = text.find(scenario);
  EXPECT_NE(at, std::string::npos) << "config/sim.yaml names another scenario";
  if (at != std::string::npos) {
    text.replace(at, scenario.size(), "scenario: " + sourcePath("config/scenarios/dev-ward.yaml").string());
  }
  const std::string path = dir.path() + "/sim.yaml";
  std::ofstream(path) << text;
  return path;
}

CommandResult runUsard(const TempDir& dir, const std::string& name, std::vector<std::string> args) {
  std::vector<std::string> argv{USARD_BIN,
                                "-c",
                                configFor(dir),
                                "--speed",
                                "0",
                                "--outputs",
                                dir.path() + "/" + name,
                                "--socket",
                                dir.path() + "/" + name + ".sock"};
  argv.insert(argv.end(), args.begin(), args.end());
  return runCommand(argv, kRunTimeout);
}

TEST(RecordReplay, ASimulatedMissionRoundTripsBitExactly) {
  TempDir dir;
  const std::string live_bag = dir.path() + "/live.bag", replay_bag = dir.path() + "/replay.bag";
  // Under a sanitizer the rendered cameras run several times slower: a
  // shorter mission keeps the three runs well inside the test's time limit.
  const CommandResult live = runUsard(dir, "live", {"--duration", kSanitizedBuild ? "4" : "8", "--record", live_bag});
  ASSERT_EQ(live.exit_code, 0) << live.err;
  const CommandResult replay = runUsard(dir, "replay", {"--replay", live_bag, "--record", replay_bag});
  ASSERT_EQ(replay.exit_code, 0) << replay.err;

  // Every sample the replay's devices published is the recorded one, bit
  // for bit, stamps included.
  const CommandResult diff = runCommand({USAR_BAG_BIN, "diff", live_bag, replay_bag}, 120s);
  EXPECT_EQ(diff.exit_code, 0) << diff.out << diff.err;
  EXPECT_EQ(diff.out, "same samples\n");

  // And the world model built from them is the same.
  const std::string a = dir.path() + "/live/latest/", b = dir.path() + "/replay/latest/";
  for (const char* f : {"map.pgm", "map.yaml", "trajectory.csv", "victims.json", "hazmats.json"}) {
    const std::string live_file = readWholeFile(a + f);
    EXPECT_FALSE(live_file.empty()) << f;
    EXPECT_TRUE(live_file == readWholeFile(b + f)) << f << " differs between the live mission and its replay";
  }
  // Two world models, not two empty lists: the victim sitting in the
  // ward's first corridor is an object within these seconds.
  const auto victims = nlohmann::json::parse(readWholeFile(a + "victims.json"));
  EXPECT_FALSE(victims.at("victims").empty()) << victims.dump();
  EXPECT_TRUE(std::filesystem::exists(a + "truth.json"));
  EXPECT_FALSE(std::filesystem::exists(b + "truth.json")) << "a replay has no ground truth to write";
  const nlohmann::json ls = statusOf(a), rs = statusOf(b);
  EXPECT_EQ(ls.at("pose"), rs.at("pose"));
  EXPECT_EQ(ls.at("fusion").at("laser_scans"), rs.at("fusion").at("laser_scans"));
  EXPECT_EQ(ls.at("detection").at("visual_frames"), rs.at("detection").at("visual_frames"));
  EXPECT_EQ(ls.at("slam").at("loop_closure").at("correction"), rs.at("slam").at("loop_closure").at("correction"));
  for (const char* device : {"laser", "visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    const auto& l = ls.at("devices").at(device);
    const auto& r = rs.at("devices").at(device);
    EXPECT_EQ(r.at("backend"), "replay");
    EXPECT_EQ(r.at("state"), "finished") << device;
    EXPECT_EQ(l.at("samples"), r.at("samples")) << device;
    EXPECT_GT(l.at("samples").get<int>(), 0) << device;
    EXPECT_EQ(l.at("errors"), r.at("errors")) << device;
    EXPECT_EQ(l.at("drops"), r.at("drops")) << device;
  }
  const auto& recording = ls.at("recording");
  EXPECT_EQ(recording.at("dropped"), 0) << "a free-running mission is recorded whole";
  EXPECT_EQ(recording.at("write_failures"), 0);
  EXPECT_TRUE(recording.at("closed").get<bool>());

  // The check can fail: another seed is another mission.
  const std::string other_bag = dir.path() + "/other.bag";
  const CommandResult other = runUsard(dir, "other", {"--duration", "2", "--seed", "7", "--record", other_bag});
  ASSERT_EQ(other.exit_code, 0) << other.err;
  const CommandResult differs = runCommand({USAR_BAG_BIN, "diff", live_bag, other_bag}, 120s);
  EXPECT_EQ(differs.exit_code, 1) << differs.out;
  EXPECT_NE(differs.out.find("/laser0/scan: message"), std::string::npos) << differs.out;
}

TEST(RecordReplay, ThePublicRosbagReplaysThroughSlam) {
  TempDir dir;
  const CommandResult first = runUsard(dir, "first", {"--replay", kPublicBag});
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const nlohmann::json s = statusOf(dir.path() + "/first/latest");
  const auto& laser = s.at("devices").at("laser");
  EXPECT_EQ(laser.at("samples"), 360) << "every scan in the bag";
  EXPECT_EQ(laser.at("errors"), 0);
  EXPECT_EQ(laser.at("state"), "finished");
  EXPECT_NE(laser.at("device_info").get<std::string>().find("/scan"), std::string::npos);
  for (const char* device : {"visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    EXPECT_EQ(s.at("devices").at(device).at("samples"), 0) << device << ": the bag holds only scans";
    EXPECT_EQ(s.at("devices").at(device).at("state"), "finished") << device;
  }
  EXPECT_EQ(s.at("fusion").at("laser_scans"), 360);
  EXPECT_EQ(s.at("slam").at("localization"), "tracking");
  EXPECT_GT(s.at("slam").at("match_score").get<double>(), 0.8) << "the last scan fits the map it built";
  EXPECT_TRUE(s.at("map").at("built").get<bool>());
  EXPECT_GE(s.at("map").at("updates").get<int>(), 10);

  // The path: a hand-carried scanner that walks about five metres round a
  // room and comes back near its start (the scan-only matcher's path).
  std::ifstream csv(dir.path() + "/first/latest/trajectory.csv");
  std::string line;
  std::getline(csv, line);
  double length = 0, px = 0, py = 0, t0 = -1, t = 0, farthest = 0, x = 0, y = 0;
  while (std::getline(csv, line)) {
    std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &x, &y);  // NOLINT(cert-err34-c): a file we wrote
    if (t0 < 0) t0 = t;
    length += std::hypot(x - px, y - py);
    farthest = std::max(farthest, std::hypot(x, y));
    px = x;
    py = y;
  }
  EXPECT_NEAR(t - t0, 35.8, 0.5) << "the trajectory spans the bag";
  EXPECT_GT(length, 3.0);
  EXPECT_LT(length, 10.0) << "a path much longer than the room's is a matcher that jitters";
  EXPECT_LT(farthest, 3.0);
  EXPECT_LT(std::hypot(x, y), 1.0) << "the walk ends near where it began";

  // Replay is deterministic: again, the same map.
  const CommandResult second = runUsard(dir, "second", {"--replay", kPublicBag});
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_TRUE(readWholeFile(dir.path() + "/first/latest/map.pgm") ==
              readWholeFile(dir.path() + "/second/latest/map.pgm"));
}

TEST(RecordReplay, AnUnreadableRecordingIsAClearErrorAtStart) {
  TempDir dir;
  const std::string garbage = dir.path() + "/garbage.bag";
  {
    std::ofstream f(garbage);
    f << "#ROSBAG? no, a text file\n";
  }
  const CommandResult r = runUsard(dir, "garbage", {"--replay", garbage});
  EXPECT_EQ(r.exit_code, 69) << "a replay's devices are required: " << r.err;
  EXPECT_NE(r.err.find("not a readable ROS1 bag"), std::string::npos) << r.err;

  const CommandResult no_dir = runUsard(dir, "nodir", {"--duration", "1", "--record", "/nonexistent/dir/x.bag"});
  EXPECT_EQ(no_dir.exit_code, 74) << no_dir.err;
  EXPECT_NE(no_dir.err.find("--record"), std::string::npos) << no_dir.err;
}

}  // namespace
}  // namespace usard::testing
