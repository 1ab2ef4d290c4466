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
  SnapshotMailbox<FusionSnapshot> snapshots;
  TrajectoryLog trajectory(10000);
  Fusion fusion(*config, clock, {wheels, imu, laser, detections}, bell, snapshots, trajectory);
  std::jthread thread([&](const std::stop_token& st) { fusion.run(st); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // warm up: the loop idles

  g_counting = true;
  for (int i = 0; i < 2000; ++i) {
    const TimePoint t = timeFromNanos(static_cast<std::int64_t>(i) * 10'000'000);
    hal::ImuSample s;
    s.header.sample_time = t;
    s.magnetic_field_ut = {1, 20, -40};
    while (!imu.ring.tryPush(s)) std::this_thread::yield();
    if (i % 2 == 0) {
      hal::WheelEncoderSample w;
      w.header.sample_time = t;
      w.left_ticks = i * 10;
      w.right_ticks = i * 11;
      while (!wheels.ring.tryPush(w)) std::this_thread::yield();
    }
    if (i % 4 == 0) {
      hal::LaserScan scan;
      scan.header.sample_time = t;
      scan.beam_count = 1081;
      scan.ranges.fill(3.0F);
      while (!laser.ring.tryPush(scan)) std::this_thread::yield();
    }
    if (i % 10 == 0) {
      hal::DetectionBatch b;
      b.header.sample_time = t;
      b.source = hal::DetectionBatch::Source::kThermal;
      b.hotspot_count = 1;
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

  FusionSnapshot snap;
  snapshots.read(snap);
  EXPECT_EQ(snap.imu_samples, 2000U) << "the window covered real work";
  EXPECT_EQ(snap.laser_scans, 500U);
  EXPECT_EQ(allocations, 0U) << "the fusion thread allocated in steady state";
}

}  // namespace
}  // namespace usard::daemon
