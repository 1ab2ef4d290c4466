// Crash safety of the world model: usard killed with SIGKILL at random
// moments of a simulated mission and started again on the same outputs
// root resumes with every object it had committed to its journal, and the
// mission's final result is that of a run without kills.

#include <gtest/gtest.h>

#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>

#include <nlohmann/json.hpp>

#include "daemon_process.hpp"
#include "usard/testing/files.hpp"
#include "usard/testing/sanitized.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;

/// config/sim.yaml on dev-ward (objects from its first seconds), written into `dir`.
std::string wardConfig(const std::string& dir) {
  std::string text = shippedConfigText("config/sim.yaml");
  const std::string scenario = "scenario: scenarios/office-loop.yaml";
  const auto at = text.find(scenario);
  EXPECT_NE(at, std::string::npos);
  if (at != std::string::npos) {
    text.replace(at, scenario.size(), "scenario: " + sourcePath("config/scenarios/dev-ward.yaml").string());
  }
  const std::string path = dir + "/ward.yaml";
  std::ofstream(path) << text;
  return path;
}

struct Seen {
  double x{0}, y{0};
  std::string state;
};

/// The objects of a `victims` reply, by id.
std::map<std::uint32_t, Seen> objectsOf(const nlohmann::json& reply) {
  std::map<std::uint32_t, Seen> out;
  for (const auto& v : reply.at("result").at("victims")) {
    out[v.at("id").get<std::uint32_t>()] = {v.at("x_m").get<double>(), v.at("y_m").get<double>(),
                                            v.at("state").get<std::string>()};
  }
  return out;
}

DaemonProcess::Options wardRun(const std::string& root, const std::string& config, const std::string& duration) {
  DaemonProcess::Options o = DaemonProcess::Options::withArgs({"--speed", "0", "--duration", duration});
  o.config = config;
  o.outputs_root = root;
  return o;
}

TEST(CrashSafety, SigkillsAtRandomMomentsLoseNoCommittedObjectAndTheMissionEndsAsWithoutThem) {
  TempDir scratch;
  const std::string config = wardConfig(scratch.path());
  const std::string root = scratch.path() + "/killed";
  // The whole mission: longer than any killed run gets (at --speed 0 about
  // 5 simulated seconds per second, under a sanitizer too with its 1 Hz
  // cameras, and a killed run lives at most 6 s).
  const std::string duration = "40";
  // Random moments, but the same ones on every run of the test.
  std::mt19937 rng(20261222);
  std::uniform_int_distribution<int> after_ms(kSanitizedBuild ? 1500 : 300, kSanitizedBuild ? 6000 : 2500);
  const int kills = kSanitizedBuild ? 5 : 20;
  std::map<std::uint32_t, Seen> committed;
  int restored_runs = 0;
  int map_resumed_runs = 0, relocalized_runs = 0;
  for (int k = 0; k < kills; ++k) {
    // A kill between keeping the newest as the previous and writing the new
    // one leaves only the previous, which a restart uses.
    const bool had_map = std::filesystem::exists(root + "/state/map-state.bin") ||
                         std::filesystem::exists(root + "/state/map-state.prev");
    // Killed runs have no end of their own (a short mission under a
    // sanitizer, whose cameras run at 1 Hz, ends in seconds).
    DaemonProcess d(wardRun(root, config, "0"));
    ASSERT_TRUE(d.waitForSocket(30s)) << d.stderrText();
    // Right after the start: every object committed before the last kill is
    // back, and the map the mission saved is what SLAM maps on from.
    const auto first = d.request({{"cmd", "victims"}});
    ASSERT_TRUE(first.has_value());
    const auto started = d.request({{"cmd", "status"}});
    ASSERT_TRUE(started.has_value());
    const bool map_resumed = started->at("result").at("slam").at("map_resumed").get<bool>();
    EXPECT_EQ(map_resumed, had_map) << "kill " << k;
    map_resumed_runs += map_resumed ? 1 : 0;
    const auto back = objectsOf(*first);
    for (const auto& [id, seen] : committed) {
      EXPECT_TRUE(back.count(id) == 1) << "kill " << k << ": object " << id << " committed before the kill is lost\n"
                                       << d.stderrText().substr(0, 1500);
    }
    if (!committed.empty() && back.size() >= committed.size()) ++restored_runs;
    std::this_thread::sleep_for(std::chrono::milliseconds(after_ms(rng)));
    // The objects of a published snapshot, then the journal version of a
    // snapshot at least as new: once the journal writer has written that
    // far, they are committed (a killed process loses nothing it wrote).
    const auto listed = d.request({{"cmd", "victims"}});
    const auto status = d.request({{"cmd", "status"}});
    ASSERT_TRUE(listed.has_value()) << d.stderrText();
    ASSERT_TRUE(status.has_value()) << d.stderrText();
    const std::uint64_t version = status->at("result").at("world_model").at("journal_version").get<std::uint64_t>();
    // The writer batches and fsyncs; under AddressSanitizer on 2 busy cores
    // it fell behind by more than 2 s now and then (1 run in 4).
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    bool caught_up = false;
    while (!caught_up && std::chrono::steady_clock::now() < deadline) {
      const auto s = d.request({{"cmd", "status"}});
      caught_up = s && s->at("result").at("journal").at("written_version").get<std::uint64_t>() >= version;
      if (!caught_up) std::this_thread::sleep_for(5ms);
    }
    ASSERT_TRUE(caught_up) << "the journal writer did not catch up within 10 s";
    if (map_resumed && !status->at("result").at("slam").at("map_relocalized_s").is_null()) ++relocalized_runs;
    d.sendSignal(SIGKILL);
    ASSERT_EQ(d.waitExit(10s), -SIGKILL);
    committed = objectsOf(*listed);
  }
  EXPECT_GE(restored_runs, kills / 2) << "most restarts had objects to restore";
  EXPECT_GE(map_resumed_runs, kills / 2) << "most restarts had a map to map on from";
  // Relocalised before the kill (the simulation starts again where the
  // mission started, one of the places searched).
  EXPECT_GE(relocalized_runs, map_resumed_runs / 2);
  std::printf("%d kills: %d restarts restored objects, %d mapped on from the saved map, %d relocalised in it\n", kills,
              restored_runs, map_resumed_runs, relocalized_runs);
  // The last start runs the mission to its end.
  {
    DaemonProcess d(wardRun(root, config, duration));
    ASSERT_TRUE(d.waitExit(kSanitizedBuild ? 600s : 180s).has_value()) << d.stderrText();
  }
  // The same mission without kills.
  const std::string clean_root = scratch.path() + "/clean";
  {
    DaemonProcess d(wardRun(clean_root, config, duration));
    ASSERT_TRUE(d.waitExit(kSanitizedBuild ? 600s : 180s).has_value()) << d.stderrText();
  }
  const auto killed = nlohmann::json::parse(readWholeFile(root + "/latest/victims.json"));
  const auto clean = nlohmann::json::parse(readWholeFile(clean_root + "/latest/victims.json"));
  const auto truth = nlohmann::json::parse(readWholeFile(clean_root + "/latest/truth.json"));
  // The result by usar-eval's rule: which victims an estimate lies within
  // 1 m of, and where the nearest estimate is. The killed run saw the start
  // of the mission several times, so its confidences may be higher; which
  // victims it found, and where, must be the same within 0.5 m.
  const auto nearest = [](const nlohmann::json& doc, double x, double y) {
    double best = 1e9, bx = 0, by = 0;
    for (const auto& v : doc.at("victims")) {
      const double d = std::hypot(v.at("x_m").get<double>() - x, v.at("y_m").get<double>() - y);
      if (d < best) {
        best = d;
        bx = v.at("x_m").get<double>();
        by = v.at("y_m").get<double>();
      }
    }
    return std::tuple<double, double, double>{best, bx, by};
  };
  int found = 0;
  for (const auto& victim : truth.at("victims")) {
    const auto& p = victim.at("position_map");
    const auto [dc, cx, cy] = nearest(clean, p[0].get<double>(), p[1].get<double>());
    const auto [dk, kx, ky] = nearest(killed, p[0].get<double>(), p[1].get<double>());
    const std::string id = victim.at("id").get<std::string>();
    EXPECT_EQ(dc <= 1.0, dk <= 1.0) << id << ": found in one run and not in the other (" << dc << " m, " << dk << " m)";
    if (dc <= 1.0 && dk <= 1.0) {
      ++found;
      EXPECT_LE(std::hypot(cx - kx, cy - ky), 0.5) << id << ": the two runs place it apart";
    }
  }
  EXPECT_GT(found, 0) << "the mission finds victims";
  // The last run mapped on from the map the killed runs left, in their
  // frame: its path ends where the run without kills ends.
  const auto lastPose = [](const std::string& csv) {
    std::istringstream in(csv);
    std::string line, last;
    while (std::getline(in, line)) {
      if (!line.empty()) last = line;
    }
    double t = 0, x = 0, y = 0;
    EXPECT_EQ(std::sscanf(last.c_str(), "%lf,%lf,%lf", &t, &x, &y), 3) << last;
    return std::pair<double, double>{x, y};
  };
  const auto [kx, ky] = lastPose(readWholeFile(root + "/latest/trajectory.csv"));
  const auto [cx, cy] = lastPose(readWholeFile(clean_root + "/latest/trajectory.csv"));
  EXPECT_LE(std::hypot(kx - cx, ky - cy), 0.3)
      << "killed (" << kx << ", " << ky << "), clean (" << cx << ", " << cy << ")";
  const auto final_status = nlohmann::json::parse(readWholeFile(root + "/latest/status.json"));
  EXPECT_TRUE(final_status.at("slam").at("map_resumed").get<bool>());
  EXPECT_FALSE(final_status.at("slam").at("map_relocalized_s").is_null());
}

}  // namespace
}  // namespace usard::testing
