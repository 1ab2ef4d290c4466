// The fusion thread must not allocate in steady state. This binary replaces
// the global operator new to count allocations while the test window is
// open; only the fusion thread runs in that window (the test thread only
// pushes into preallocated rings and sleeps).

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <thread>

#include "usard/daemon/fusion.hpp"

// Our operator new is malloc, so free() in operator delete matches; GCC
// cannot see through the replacement and warns.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  return operator new(size);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

namespace usard::daemon {
namespace {

TEST(FusionNoMalloc, SteadyStateFusionDoesNotAllocate) {
  auto config = std::make_unique<DaemonConfig>();
  hal::SimClock clock(0.0);
  hal::Doorbell bell;
  hal::SensorStream<hal::WheelEncoderSample> wheels(2048, bell);
  hal::SensorStream<hal::ImuSample> imu(4096, bell);
  hal::SensorStream<hal::LaserScan> laser(1024, bell);
  hal::SensorStream<hal::DetectionBatch> detections(256, bell);
  SharedSnapshots<FusionSnapshot> snapshots{FusionSnapshot::reserved()};
  TrajectoryLog trajectory(10000);
  Fusion fusion(*config, clock, {wheels, imu, laser, detections}, bell, snapshots, trajectory);
  std::jthread thread([&](const std::stop_token& st) { fusion.run(st); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // warm up: the loop idles

  // The first 400 IMU samples (4 s) warm up: the map is created and grows
  // to the room; counting starts once fusion has taken them all.
  constexpr int kWarmUp = 400;
  for (int i = 0; i < 2000 + kWarmUp; ++i) {
    if (i == kWarmUp) {
      // The newest samples wait for the next watermark; the rest are fused.
      FusionSnapshot now;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      do {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        now = *snapshots.read();
      } while (now.imu_samples + 5 < static_cast<std::uint64_t>(kWarmUp) &&
               std::chrono::steady_clock::now() < deadline);
      ASSERT_GE(now.imu_samples + 5, static_cast<std::uint64_t>(kWarmUp));
      g_counting = true;
    }
    const TimePoint t = timeFromNanos(static_cast<std::int64_t>(i) * 10'000'000);
    hal::ImuSample s;
    s.header.sample_time = t;
    s.magnetic_field_ut = {1, 20, -40};
    while (!imu.ring.tryPush(s)) std::this_thread::yield();
    if (i % 2 == 0) {
      hal::WheelEncoderSample w;
      w.header.sample_time = t;
      // Turning slowly on the spot in a round room: the scans stay the same.
      w.left_ticks = -i;
      w.right_ticks = i;
      while (!wheels.ring.tryPush(w)) std::this_thread::yield();
    }
    if (i % 4 == 0) {
      hal::LaserScan scan;
      scan.header.sample_time = t;
      scan.beam_count = 1081;
      scan.angle_min_rad = -2.356F;
      scan.angle_increment_rad = 0.004363F;
      scan.range_min_m = 0.1F;
      scan.range_max_m = 30.0F;
      scan.ranges.fill(3.0F);  // a round room, 3 m around the laser
      while (!laser.ring.tryPush(scan)) std::this_thread::yield();
    }
    if (i % 10 == 0) {
      hal::DetectionBatch b;
      b.header.sample_time = t;
      b.source = hal::DetectionBatch::Source::kThermal;
      b.found = b.count = 1;
      // A warm body in the middle of the image, 3 m away by the laser: the
      // world model creates, updates and publishes objects in the window.
      hal::Detection& d = b.detections[0];
      d.kind = hal::Detection::Kind::kHotspot;
      d.x_px = 75;
      d.y_px = 45;
      d.width_px = 10;
      d.height_px = 30;
      d.center_x_px = 80;
      d.center_y_px = 60;
      d.mean_celsius = 33;
      d.max_celsius = 35;
      while (!detections.ring.tryPush(b)) std::this_thread::yield();
    }
    for (auto* p : {&wheels.progress, &imu.progress, &laser.progress, &detections.progress}) p->advanceWatermark(t);
    bell.ring();
  }
  for (auto* p : {&wheels.progress, &imu.progress, &laser.progress, &detections.progress}) p->finish();
  bell.ring();
  while (!fusion.missionComplete()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  g_counting = false;
  const std::uint64_t allocations = g_allocations.load();

  const FusionSnapshot snap = *snapshots.read();
  EXPECT_EQ(snap.imu_samples, 2400U) << "the window covered real work";
  EXPECT_EQ(snap.laser_scans, 600U);
  EXPECT_GT(snap.map_updates, 0U) << "SLAM ran: the scans built a map";
  EXPECT_GT(snap.match_score, 0.5) << "and were matched against it";
  EXPECT_GT(snap.world_model_hypotheses, 200U) << "the world model ran in the window";
  EXPECT_FALSE(snap.victims.empty());
  EXPECT_EQ(snap.object_list_growths, 0U);
  EXPECT_EQ(allocations, 0U) << "the fusion thread allocated in steady state";
}

}  // namespace
}  // namespace usard::daemon
