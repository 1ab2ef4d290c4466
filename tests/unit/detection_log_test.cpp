// detections.jsonl: each hypothesis as one JSON line, written by its own
// thread; the overflow policy of a real-time producer.

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "usard/daemon/detection_log.hpp"
#include "usard/testing/scratch_dir.hpp"

namespace usard::daemon {
namespace {

using namespace std::chrono_literals;

HypothesisRecord hotspotRecord(double t, std::uint32_t object) {
  HypothesisRecord r;
  r.time_s = t;
  r.sensor = worldmodel::Sensor::kThermal;
  r.kind = hal::Detection::Kind::kHotspot;
  r.distance_source = worldmodel::DistanceSource::kLaser;
  r.outcome = object == 0 ? worldmodel::HypothesisOutcome::kLowWeight : worldmodel::HypothesisOutcome::kUpdated;
  r.box = {10, 20, 8, 12};
  r.mean_celsius = 33.5F;
  r.score = 0.8;
  r.z = {3.2, -0.1, 0.05};
  r.laser_range_m = 3.0;
  r.object_id = object;
  r.lambda = 0.7;
  r.robot = {1.0, 2.0, 0.5};
  return r;
}

std::vector<nlohmann::json> readLines(const std::string& path) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

TEST(DetectionLog, EachHypothesisIsALineWithItsZItsOutcomeAndItsObject) {
  const nlohmann::json j = nlohmann::json::parse(hypothesisRecordLine(hotspotRecord(12.5, 7)));
  EXPECT_EQ(j["sensor"], "thermal");
  EXPECT_EQ(j["kind"], "hotspot");
  EXPECT_DOUBLE_EQ(j["t"].get<double>(), 12.5);
  EXPECT_EQ(j["box"], nlohmann::json::array({10.0, 20.0, 8.0, 12.0}));
  EXPECT_DOUBLE_EQ(j["z"]["d_m"].get<double>(), 3.2);
  EXPECT_EQ(j["distance"], "laser");
  EXPECT_DOUBLE_EQ(j["laser_range_m"].get<double>(), 3.0);
  EXPECT_EQ(j["outcome"], "updated");
  EXPECT_EQ(j["object"], 7);
  EXPECT_TRUE(j["probability"].is_null()) << "not calibrated";
  const nlohmann::json dropped = nlohmann::json::parse(hypothesisRecordLine(hotspotRecord(1.0, 0)));
  EXPECT_TRUE(dropped["object"].is_null());
  EXPECT_EQ(dropped["outcome"], "low_weight");
  HypothesisRecord nan = hotspotRecord(1.0, 0);
  nan.score = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(nlohmann::json::parse(hypothesisRecordLine(nan))["s"].is_null()) << "NaN is null, still JSON";
}

TEST(DetectionLog, TheWriterThreadWritesEveryRecordAndAFlushWaitsForThem) {
  testing::ScratchDir dir("usard-detlog");
  std::filesystem::create_directories(dir.path());
  const std::string path = dir.path() + "/detections.jsonl";
  auto log = DetectionLog::create(path, /*free_running=*/false);
  ASSERT_TRUE(log.has_value()) << log.error().message;
  std::jthread writer([&](const std::stop_token& st) { (*log)->run(st); });
  for (int i = 0; i < 100; ++i) (*log)->record(hotspotRecord(i * 0.1, 3));
  ASSERT_TRUE((*log)->flush(5s));
  const auto lines = readLines(path);
  ASSERT_EQ(lines.size(), 100U);
  EXPECT_DOUBLE_EQ(lines[99]["t"].get<double>(), 9.9);
  EXPECT_EQ((*log)->status()["records"], 100);
  EXPECT_EQ((*log)->status()["dropped"], 0);
}

TEST(DetectionLog, ARealTimeProducerDropsWhatTheFullQueueCannotTakeAndTheLogSaysSo) {
  testing::ScratchDir dir("usard-detlog");
  std::filesystem::create_directories(dir.path());
  const std::string path = dir.path() + "/detections.jsonl";
  auto log = DetectionLog::create(path, /*free_running=*/false);
  ASSERT_TRUE(log.has_value());
  // No writer yet: the queue fills, and the rest is dropped, not waited for.
  for (std::size_t i = 0; i < DetectionLog::kQueueCapacity + 5; ++i) (*log)->record(hotspotRecord(1.0, 1));
  EXPECT_EQ((*log)->status()["dropped"], 5);
  {
    std::jthread writer([&](const std::stop_token& st) { (*log)->run(st); });
    ASSERT_TRUE((*log)->flush(10s));
  }
  const auto lines = readLines(path);
  ASSERT_EQ(lines.size(), DetectionLog::kQueueCapacity + 1);
  EXPECT_EQ(lines[0]["dropped"], 5) << "where the gap is";
}

TEST(DetectionLog, AnUnwritablePathIsAClearError) {
  auto log = DetectionLog::create("/nonexistent-dir/detections.jsonl", true);
  ASSERT_FALSE(log.has_value());
  EXPECT_NE(log.error().message.find("/nonexistent-dir/detections.jsonl"), std::string::npos);
}

}  // namespace
}  // namespace usard::daemon
