#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <thread>

#include "usard/daemon/fusion.hpp"

namespace usard::daemon {
namespace {

TimePoint ms(int v) {
  return timeFromNanos(static_cast<std::int64_t>(v) * 1'000'000);
}

struct Rig {
  DaemonConfig config;
  hal::SimClock clock{0.0};
  hal::Doorbell bell;
  hal::SensorStream<hal::WheelEncoderSample> wheels{256, bell};
  hal::SensorStream<hal::ImuSample> imu{256, bell};
  hal::SensorStream<hal::LaserScan> laser{16, bell};
  hal::SensorStream<hal::DetectionBatch> detections{16, bell};
  SnapshotMailbox<FusionSnapshot> snapshots;
  TrajectoryLog trajectory{1000};
  Fusion fusion{config, clock, {wheels, imu, laser, detections}, bell, snapshots, trajectory};

  FusionSnapshot runToEnd() {
    std::jthread t([this](const std::stop_token& st) { fusion.run(st); });
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!fusion.missionComplete() && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_TRUE(fusion.missionComplete());
    t.request_stop();
    t.join();
    FusionSnapshot s;
    snapshots.read(s);
    return s;
  }
};

hal::WheelEncoderSample wheel(int t_ms, std::int64_t left, std::int64_t right) {
  hal::WheelEncoderSample s;
  s.header.sample_time = ms(t_ms);
  s.left_ticks = left;
  s.right_ticks = right;
  return s;
}

TEST(Fusion, IntegratesWheelOdometryAndEndsWhenAllInputsEnd) {
  auto rig = std::make_unique<Rig>();
  const double ticks_per_m = rig->config.wheel_encoders.ticks_per_revolution /
                             (2 * std::numbers::pi * rig->config.wheel_encoders.wheel_radius_m);
  for (int i = 0; i <= 100; ++i) {
    const auto ticks = static_cast<std::int64_t>(std::llround(0.01 * i * ticks_per_m));  // 1 cm per sample
    ASSERT_TRUE(rig->wheels.ring.tryPush(wheel(i * 20, ticks, ticks)));
  }
  for (auto* p : {&rig->wheels.progress, &rig->imu.progress, &rig->laser.progress, &rig->detections.progress}) {
    p->finish();
  }
  const FusionSnapshot s = rig->runToEnd();
  EXPECT_TRUE(s.mission_complete);
  EXPECT_EQ(s.wheel_samples, 101U);
  // The EKF fuses wheel velocities (robot_localization's convention), so
  // the first 20 ms interval, before any velocity is known, is missing: one
  // centimetre of the metre.
  EXPECT_NEAR(s.pose.pose.x, 0.99, 2e-3);
  EXPECT_NEAR(s.pose.pose.y, 0.0, 1e-9);
  EXPECT_EQ(s.fused_until, ms(2000));
  EXPECT_GT(rig->trajectory.size(), 10U);
  EXPECT_EQ(rig->clock.now(), ms(2000)) << "a free-running clock follows fusion's progress";
}

TEST(Fusion, WaitsForAStreamThatHasNotCaughtUp) {
  auto rig = std::make_unique<Rig>();
  ASSERT_TRUE(rig->wheels.ring.tryPush(wheel(100, 0, 0)));
  rig->imu.progress.advanceWatermark(ms(50));  // the IMU may still send t in [50, 100)
  rig->laser.progress.finish();
  rig->detections.progress.finish();
  std::jthread t([&](const std::stop_token& st) { rig->fusion.run(st); });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  FusionSnapshot s;
  rig->snapshots.read(s);
  EXPECT_EQ(s.wheel_samples, 0U) << "the wheel sample must wait for the IMU";
  EXPECT_EQ(s.blocking_stream, 1) << "and the IMU is named as the blocker";
  hal::ImuSample imu;
  imu.header.sample_time = ms(60);
  ASSERT_TRUE(rig->imu.ring.tryPush(imu));
  rig->imu.progress.finish();
  rig->wheels.progress.finish();
  rig->bell.ring();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!rig->fusion.missionComplete() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  t.request_stop();
  t.join();
  rig->snapshots.read(s);
  EXPECT_EQ(s.imu_samples, 1U);
  EXPECT_EQ(s.wheel_samples, 1U);
  EXPECT_EQ(s.late_samples, 0U) << "the IMU sample at 60 ms went before the wheels at 100 ms";
}

}  // namespace
}  // namespace usard::daemon
