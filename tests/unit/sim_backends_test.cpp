#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "usard/core/diff_drive_odometry.hpp"
#include "usard/hal/sim/sim_backends.hpp"

namespace usard::hal::sim {
namespace {

/// Runs one simulated device until its mission ends and returns what it sent.
template <typename Iface, typename Msg>
std::vector<Msg> runDevice(typename Iface::Options options, std::uint64_t seed, double mission_s,
                           std::vector<FaultSpec> faults = {}, DeviceHealth* health_out = nullptr,
                           const char* device_class = "laser") {
  BackendRegistry registry;
  SimContext ctx;
  ctx.faults[device_class] = std::move(faults);
  ctx.world = std::make_shared<const SimWorld>(SimWorld::circleRoom());
  ctx.seed = seed;
  ctx.mission_end = TimePoint{} + durationFromSeconds(mission_s);
  registerSimBackends(registry, ctx);
  SimClock clock(0.0);
  Doorbell bell;
  SensorStream<Msg> stream(1024, bell);
  DeviceHealth local_health;
  DeviceHealth& health = health_out != nullptr ? *health_out : local_health;
  SensorPublisher<Msg> pub(DeviceId::fromString(options.id), stream, health, clock, options.rate_hz);
  auto device = registry.create<Iface>(options, pub);
  EXPECT_TRUE(device.has_value());
  if (!device) return {};
  EXPECT_TRUE((*device)->open().has_value());
  std::stop_source stop;
  for (int guard = 0; guard < 1'000'000; ++guard) {
    if ((*device)->step(stop.get_token()) == StepResult::kFinished) break;
  }
  EXPECT_TRUE(stream.progress.finished());
  std::vector<Msg> out;
  Msg m;
  while (stream.ring.tryPop(m)) out.push_back(m);
  return out;
}

LaserOptions laserOptions() {
  LaserOptions o;
  o.backend = "sim";
  o.id = "laser0";
  o.rate_hz = 40;
  return o;
}

TEST(SimLaser, SameSeedSameScansDifferentSeedDifferentNoise) {
  const auto a = runDevice<LaserScanner, LaserScan>(laserOptions(), 42, 0.5);
  const auto b = runDevice<LaserScanner, LaserScan>(laserOptions(), 42, 0.5);
  const auto c = runDevice<LaserScanner, LaserScan>(laserOptions(), 43, 0.5);
  ASSERT_EQ(a.size(), 20U);  // 40 Hz for 0.5 s
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].header.sample_time, b[i].header.sample_time);
    ASSERT_EQ(a[i].ranges, b[i].ranges) << "scan " << i;
  }
  EXPECT_NE(a[0].ranges, c[0].ranges);
}

FaultSpec faultAt(FaultMode mode, double at_s, double duration_s) {
  FaultSpec f;
  f.mode = mode;
  f.at_s = at_s;
  f.duration_s = duration_s;
  return f;
}

std::size_t countIn(const std::vector<LaserScan>& scans, double from_s, double to_s) {
  std::size_t n = 0;
  for (const auto& s : scans) {
    const double t = toSeconds(s.header.sample_time);
    if (t >= from_s && t < to_s) ++n;
  }
  return n;
}

TEST(SimFaults, OffSendsNothingInItsWindow) {
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 3.0, {faultAt(FaultMode::kOff, 1.0, 1.0)});
  EXPECT_EQ(countIn(scans, 1.0, 2.0), 0U);
  EXPECT_EQ(countIn(scans, 0.0, 1.0), 40U);
  EXPECT_EQ(countIn(scans, 2.0, 3.0), 40U);
}

TEST(SimFaults, StuckRepeatsTheLastScan) {
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 2.0, {faultAt(FaultMode::kStuck, 1.0, 0.5)});
  ASSERT_EQ(scans.size(), 80U);
  for (std::size_t i = 40; i < 60; ++i) EXPECT_EQ(scans[i].ranges, scans[39].ranges) << i;
  EXPECT_NE(scans[61].ranges, scans[39].ranges) << "fresh data after the fault";
  EXPECT_LT(scans[40].header.sample_time, scans[41].header.sample_time) << "timestamps still advance";
}

TEST(SimFaults, GarbageIsCountedAsErrorsAndDropped) {
  DeviceHealth health;
  const auto scans =
      runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 2.0, {faultAt(FaultMode::kGarbage, 0.5, 0.5)}, &health);
  EXPECT_EQ(countIn(scans, 0.5, 1.0), 0U);
  EXPECT_EQ(health.errors.load(), 20U);
  EXPECT_EQ(health.drops.load(), 20U);
  EXPECT_NE(health.lastError().find("garbage"), std::string::npos);
}

TEST(SimFaults, SlowSendsEveryNthScan) {
  auto slow = faultAt(FaultMode::kSlow, 0.0, 1.0);
  slow.slow_factor = 4;
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 2.0, {slow});
  EXPECT_EQ(countIn(scans, 0.0, 1.0), 10U);
  EXPECT_EQ(countIn(scans, 1.0, 2.0), 40U);
}

TEST(SimFaults, IntermittentLosesAboutItsShare) {
  DeviceHealth health;
  auto flaky = faultAt(FaultMode::kIntermittent, 0.0, 10.0);
  flaky.drop_probability = 0.5;
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 10.0, {flaky}, &health);
  EXPECT_NEAR(static_cast<double>(scans.size()), 200.0, 40.0);
  EXPECT_EQ(scans.size() + health.drops.load(), 400U);
}

TEST(SimFaults, DelayedKeepsEverySampleAndItsTime) {
  auto late = faultAt(FaultMode::kDelayed, 0.0, 1.0);
  late.delay_s = 0.3;
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 1.0, {late});
  ASSERT_EQ(scans.size(), 40U);
  EXPECT_EQ(scans[10].header.sample_time, timeFromNanos(250'000'000));
}

TEST(SimLaser, RangesMatchTheRoomGeometry) {
  const auto scans = runDevice<LaserScanner, LaserScan>(laserOptions(), 1, 0.1);
  ASSERT_FALSE(scans.empty());
  const LaserScan& s = scans.front();
  ASSERT_EQ(s.beam_count, 1081U);
  EXPECT_NEAR(s.angle_min_rad, -135.0 * std::numbers::pi / 180.0, 1e-6);
  // At t = 0 the robot is at (7, 4) facing +y; the laser sits 0.2 m ahead.
  // The middle beam looks straight at the wall y = 8: 3.8 m.
  EXPECT_NEAR(s.ranges[540], 3.8, 0.05);
  // 90 degrees to the right of +y is +x: the wall x = 10, 3 m away.
  EXPECT_NEAR(s.ranges[540 - 360], 3.0, 0.05);
}

/// 50 Hz encoders on 0.1 m wheels, 0.5 m apart, 4096 ticks per turn.
WheelEncoderOptions wheelOptions(double slip_noise) {
  WheelEncoderOptions o;
  o.backend = "sim";
  o.id = "wheels0";
  o.rate_hz = 50;
  o.wheel_radius_m = 0.1;
  o.track_width_m = 0.5;
  o.ticks_per_revolution = 4096;
  o.slip_noise = slip_noise;
  return o;
}

TEST(SimWheelEncoders, TicksIntegrateToTheGroundTruthPath) {
  const WheelEncoderOptions o = wheelOptions(0.0);
  const auto samples = runDevice<WheelEncoders, WheelEncoderSample>(o, 7, 10.0);
  ASSERT_EQ(samples.size(), 500U);
  DiffDriveParameters p{0.1, 0.5, 4096, 0.02};
  DiffDriveOdometry odo(p);
  for (const auto& s : samples) odo.update(s.left_ticks, s.right_ticks);
  // The robot drives 0.4 m/s on a 2 m circle: after 9.98 s it has turned
  // 1.996 rad; in the start frame it is at R*(sin(a), 1 - cos(a)).
  const double a = 0.2 * 9.98;
  EXPECT_NEAR(odo.estimate().pose.x, 2.0 * std::sin(a), 0.01);
  EXPECT_NEAR(odo.estimate().pose.y, 2.0 * (1 - std::cos(a)), 0.01);
  EXPECT_NEAR(odo.estimate().pose.yaw, a, 0.01);
}

TEST(SimWheelEncoders, SlipMakesTheTicksSeedDependent) {
  const WheelEncoderOptions o = wheelOptions(0.01);
  const auto a = runDevice<WheelEncoders, WheelEncoderSample>(o, 1, 2.0);
  const auto b = runDevice<WheelEncoders, WheelEncoderSample>(o, 2, 2.0);
  ASSERT_EQ(a.size(), b.size());
  const double travel_a = static_cast<double>(a.back().left_ticks - a.front().left_ticks);
  const double travel_b = static_cast<double>(b.back().left_ticks - b.front().left_ticks);
  EXPECT_NE(travel_a, travel_b);
  EXPECT_NEAR(travel_a, travel_b, 0.01 * travel_a);
}

TEST(SimWheelEncoders, CanFramesDecodeBackToTheTrueTicks) {
  const WheelEncoderOptions o = wheelOptions(0.0);
  const auto samples = runDevice<WheelEncoders, WheelEncoderSample>(o, 11, 4.0);
  ASSERT_EQ(samples.size(), 200U);
  // The registers start at arbitrary values; the travel since the first
  // sample must be the ground truth: 0.4 m/s on a 2 m circle at 0.2 rad/s.
  const double ticks_per_m = 4096 / (2 * std::numbers::pi * 0.1);
  for (std::size_t i = 1; i < samples.size(); ++i) {
    const double t = 0.02 * static_cast<double>(i);
    const auto expected_left = static_cast<std::int64_t>(std::floor((0.4 - 0.2 * 0.25) * t * ticks_per_m));
    const auto expected_right = static_cast<std::int64_t>(std::floor((0.4 + 0.2 * 0.25) * t * ticks_per_m));
    ASSERT_NEAR(static_cast<double>(samples[i].left_ticks - samples[0].left_ticks), static_cast<double>(expected_left),
                1.0)
        << i;
    ASSERT_NEAR(static_cast<double>(samples[i].right_ticks - samples[0].right_ticks),
                static_cast<double>(expected_right), 1.0)
        << i;
  }
  EXPECT_NEAR(samples[100].right_ticks_per_s, 0.45 * ticks_per_m, 1.0);
}

TEST(SimWheelEncoders, AHeartbeatGapIsReportedAsAnError) {
  const WheelEncoderOptions o = wheelOptions(0.0);
  DeviceHealth healthy;
  const auto all = runDevice<WheelEncoders, WheelEncoderSample>(o, 1, 10.0, {}, &healthy, "wheel_encoders");
  EXPECT_EQ(all.size(), 500U);
  EXPECT_EQ(healthy.errors.load(), 0U) << healthy.lastError();
  // The controllers fall silent for 4 s: their heartbeats stop with their PDOs.
  DeviceHealth gap;
  FaultSpec off;
  off.mode = FaultMode::kOff;
  off.at_s = 3.0;
  off.duration_s = 4.0;
  const auto some = runDevice<WheelEncoders, WheelEncoderSample>(o, 1, 10.0, {off}, &gap, "wheel_encoders");
  EXPECT_EQ(some.size(), 300U);
  EXPECT_EQ(gap.errors.load(), 2U) << "one per controller";
  EXPECT_NE(gap.lastError().find("heartbeat was lost"), std::string::npos) << gap.lastError();
}

TEST(SimImu, CompassAndGyroFollowTheRobot) {
  ImuOptions o;
  o.backend = "sim";
  o.id = "imu0";
  o.rate_hz = 100;
  const auto samples = runDevice<Imu, ImuSample>(o, 3, 1.0);
  ASSERT_EQ(samples.size(), 100U);
  double mean_rate = 0;
  for (const auto& s : samples) mean_rate += s.angular_velocity_rad_s[2];
  EXPECT_NEAR(mean_rate / 100.0, 0.2, 0.002);
  EXPECT_NEAR(samples[0].linear_acceleration_m_s2[2], 9.80665, 0.2);
}

TEST(SimBackends, RejectsANonPositiveRate) {
  BackendRegistry registry;
  SimContext ctx;
  ctx.world = std::make_shared<const SimWorld>(SimWorld::circleRoom());
  registerSimBackends(registry, ctx);
  SimClock clock(0.0);
  Doorbell bell;
  SensorStream<LaserScan> stream(4, bell);
  DeviceHealth health;
  SensorPublisher<LaserScan> pub(DeviceId::fromString("l"), stream, health, clock, 1.0);
  auto o = laserOptions();
  o.rate_hz = 0;
  EXPECT_FALSE(registry.create<LaserScanner>(o, pub).has_value());
  o.rate_hz = 40;
  o.backend = "hokuyo-serial";
  auto missing = registry.create<LaserScanner>(o, pub);
  ASSERT_FALSE(missing.has_value());
  EXPECT_NE(missing.error().message.find("hokuyo-serial"), std::string::npos);
  EXPECT_NE(missing.error().message.find("available: sim"), std::string::npos);
}

TEST(SimWorld, UnknownScenarioNamesTheKnownOnes) {
  auto w = SimWorld::fromScenarioName("warehouse");
  ASSERT_FALSE(w.has_value());
  EXPECT_NE(w.error().message.find("builtin:circle-room"), std::string::npos);
}

TEST(DeviceSeed, DependsOnRunSeedAndDevice) {
  EXPECT_EQ(deviceSeed(1, "laser0"), deviceSeed(1, "laser0"));
  EXPECT_NE(deviceSeed(1, "laser0"), deviceSeed(2, "laser0"));
  EXPECT_NE(deviceSeed(1, "laser0"), deviceSeed(1, "imu0"));
}

}  // namespace
}  // namespace usard::hal::sim
