// The replay backend plays a recording through the same publisher path as
// every other backend: the samples, their times and the device's counters
// come out as recorded.

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "usard/hal/backend_registry.hpp"
#include "usard/hal/replay/bag_file.hpp"
#include "usard/hal/replay/replay_backends.hpp"

namespace usard::hal::replay {
namespace {

namespace fs = std::filesystem;

std::string tempPath(const std::string& name) {
  return (fs::temp_directory_path() / ("usard-replay-test-" + std::to_string(::getpid()) + "-" + name + ".bag"))
      .string();
}

RecordingHeader simulated() {
  RecordingHeader h;
  h.clock_offset_ns = kSimulatedEpochNs;
  h.simulated = true;
  return h;
}

/// Steps a device until its stream finishes (bounded).
template <typename Device>
int runToEnd(Device& device) {
  std::stop_source stop;
  int steps = 0;
  for (; steps < 100'000; ++steps) {
    if (device.step(stop.get_token()) == StepResult::kFinished) break;
  }
  return steps;
}

TEST(ReplayBackend, PlaysSamplesWithTheirTimesAndCounters) {
  const std::string path = tempPath("wheels");
  std::vector<WheelEncoderSample> written;
  {
    auto writer = BagWriter::create(path, simulated(), BagCompression::kLz4);
    ASSERT_TRUE(writer);
    for (int i = 0; i < 300; ++i) {
      WheelEncoderSample s;
      s.header.device = DeviceId::fromString("wheels0");
      s.header.sample_time = timeFromNanos(20'000'000LL * i);
      s.header.device_time_ns = 5'000'000'000LL + 20'000'123LL * i;
      s.header.sequence = static_cast<std::uint64_t>(i);
      s.header.error_count = static_cast<std::uint64_t>(i / 100);  // the device reported errors at 100 and 200
      s.header.drop_count = static_cast<std::uint64_t>(i / 50);
      s.left_ticks = 10 * i;
      s.right_ticks = -7 * i;
      ASSERT_TRUE((*writer)->write(s, 4096));
      written.push_back(s);
    }
  }
  SimClock clock(0.0);  // free-running: as fast as the consumer takes them
  Doorbell bell;
  SensorStream<WheelEncoderSample> stream(512, bell);
  DeviceHealth health;
  WheelEncoders::Publisher publisher(DeviceId::fromString("wheels0"), stream, health, clock, 50.0);
  BackendRegistry registry;
  registerReplayBackends(registry, makeReplayContext());
  WheelEncoderOptions options;
  options.backend = "replay";
  options.id = "wheels0";
  options.endpoint = path;
  auto device = registry.create<WheelEncoders>(options, publisher);
  ASSERT_TRUE(device) << device.error().message;
  ASSERT_TRUE((*device)->open());
  EXPECT_NE(health.deviceInfo().find("/wheels0/joint_states"), std::string::npos) << health.deviceInfo();
  runToEnd(**device);
  EXPECT_TRUE(stream.progress.finished());
  std::size_t i = 0;
  WheelEncoderSample got;
  while (stream.ring.tryPop(got)) {
    ASSERT_LT(i, written.size());
    const auto& want = written[i];
    EXPECT_EQ(toNanos(got.header.sample_time), toNanos(want.header.sample_time));
    EXPECT_EQ(got.header.device_time_ns, want.header.device_time_ns);
    EXPECT_EQ(got.header.sequence, want.header.sequence);
    EXPECT_EQ(got.header.error_count, want.header.error_count) << "sample " << i;
    EXPECT_EQ(got.header.drop_count, want.header.drop_count) << "sample " << i;
    EXPECT_EQ(got.left_ticks, want.left_ticks);
    EXPECT_EQ(got.right_ticks, want.right_ticks);
    ++i;
  }
  EXPECT_EQ(i, written.size());
  EXPECT_EQ(health.errors.load(), 2U) << "the recorded device's errors show in the replayed device's health";
  EXPECT_EQ(health.drops.load(), 5U);
  (*device)->close();
  fs::remove(path);
}

TEST(ReplayBackend, PlaysFramesThroughTheFramePool) {
  const std::string path = tempPath("thermal");
  std::mt19937 rng(3);
  std::vector<std::vector<std::byte>> frames;
  {
    auto writer = BagWriter::create(path, simulated(), BagCompression::kNone);
    ASSERT_TRUE(writer);
    FrameRef f;
    f.width = 160;
    f.height = 120;
    f.format = PixelFormat::kY16;
    f.stride_bytes = 320;
    for (int i = 0; i < 20; ++i) {
      f.header.device = DeviceId::fromString("thermal0");
      f.header.sample_time = timeFromNanos(115'000'000LL * i);
      f.header.sequence = static_cast<std::uint64_t>(i);
      f.telemetry_frame_counter = static_cast<std::uint32_t>(3 * i);
      std::vector<std::byte> px(320 * 120);
      for (auto& p : px) p = static_cast<std::byte>(rng());
      ASSERT_TRUE((*writer)->write(f, px.data()));
      frames.push_back(px);
    }
  }
  SimClock clock(0.0);
  Doorbell bell;
  FrameExchange exchange(2, 320 * 120, bell);
  DeviceHealth health;
  ThermalCamera::Publisher publisher(DeviceId::fromString("thermal0"), exchange, health, clock, 8.7, PixelFormat::kY16,
                                     160, 120);
  BackendRegistry registry;
  registerReplayBackends(registry, makeReplayContext());
  ThermalCameraOptions options;
  options.backend = "replay";
  options.id = "thermal0";
  options.endpoint = path;
  auto device = registry.create<ThermalCamera>(options, publisher);
  ASSERT_TRUE(device);
  ASSERT_TRUE((*device)->open());
  std::stop_source stop;
  std::size_t seen = 0;
  for (int step = 0; step < 100'000; ++step) {
    const StepResult r = (*device)->step(stop.get_token());
    FrameRef f;
    while (exchange.tryPop(f)) {  // a consumer that keeps up
      ASSERT_LT(seen, frames.size());
      EXPECT_EQ(toNanos(f.header.sample_time), 115'000'000LL * static_cast<std::int64_t>(seen));
      EXPECT_EQ(f.telemetry_frame_counter, 3U * seen);
      EXPECT_EQ(std::memcmp(exchange.pixels(f.buffer), frames[seen].data(), frames[seen].size()), 0)
          << "frame " << seen;
      exchange.release(f.buffer);
      ++seen;
    }
    if (r == StepResult::kFinished) break;
  }
  EXPECT_EQ(seen, frames.size());

  // A camera configured for another size gets a clear error, not a crash.
  SimClock clock2(0.0);
  FrameExchange small(2, 80 * 60 * 2, bell);
  DeviceHealth health2;
  ThermalCamera::Publisher publisher2(DeviceId::fromString("thermal0"), small, health2, clock2, 8.7, PixelFormat::kY16,
                                      80, 60);
  options.width = 80;
  options.height = 60;
  auto mismatched = registry.create<ThermalCamera>(options, publisher2);
  ASSERT_TRUE(mismatched);
  ASSERT_TRUE((*mismatched)->open());
  runToEnd(**mismatched);
  EXPECT_NE(health2.lastError().find("160x120 frames; the config says 80x60"), std::string::npos)
      << health2.lastError();
  fs::remove(path);
}

TEST(ReplayBackend, AMissingRecordingFailsToOpen) {
  SimClock clock(0.0);
  Doorbell bell;
  SensorStream<LaserScan> stream(4, bell);
  DeviceHealth health;
  LaserScanner::Publisher publisher(DeviceId::fromString("laser0"), stream, health, clock, 40.0);
  BackendRegistry registry;
  registerReplayBackends(registry, makeReplayContext());
  LaserOptions options;
  options.backend = "replay";
  options.id = "laser0";
  options.endpoint = "/nonexistent/mission.bag";
  auto device = registry.create<LaserScanner>(options, publisher);
  ASSERT_TRUE(device);
  auto opened = (*device)->open();
  ASSERT_FALSE(opened);
  EXPECT_NE(opened.error().message.find("/nonexistent/mission.bag"), std::string::npos);
}

}  // namespace
}  // namespace usard::hal::replay
