#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <numbers>
#include <thread>

#include "usard/core/worldmodel/measurement.hpp"
#include "usard/daemon/fusion.hpp"

namespace usard::daemon {
namespace {

TimePoint ms(int v) {
  return timeFromNanos(static_cast<std::int64_t>(v) * 1'000'000);
}

// A real-time clock that stands where the test puts it.
class SteppedClock final : public hal::Clock {
 public:
  explicit SteppedClock(TimePoint t) : now_ns_(toNanos(t)) {}
  TimePoint now() const noexcept override { return timeFromNanos(now_ns_.load()); }
  bool sleepUntil(TimePoint, const std::stop_token&) const noexcept override { return false; }
  bool isSimulated() const noexcept override { return false; }
  void set(TimePoint t) noexcept { now_ns_.store(toNanos(t)); }

 private:
  std::atomic<std::int64_t> now_ns_;
};

/// Fusion with its inputs, on a clock of type ClockT (made from `clock_args`).
template <typename ClockT>
struct RigOn {
  template <typename... ClockArgs>
  explicit RigOn(ClockArgs... clock_args) : clock(clock_args...) {}

  DaemonConfig config;
  ClockT clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::WheelEncoderSample> wheels{256, bell};
  hal::SensorStream<hal::ImuSample> imu{256, bell};
  hal::SensorStream<hal::LaserScan> laser{16, bell};
  hal::SensorStream<hal::DetectionBatch> detections{16, bell};
  SharedSnapshots<FusionSnapshot> snapshots{FusionSnapshot::reserved()};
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
    return *snapshots.read();
  }
};
struct Rig : RigOn<hal::SimClock> {
  Rig() : RigOn(0.0) {}  // free-running simulated time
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
  FusionSnapshot s = *rig->snapshots.read();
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
  s = *rig->snapshots.read();
  EXPECT_EQ(s.imu_samples, 1U);
  EXPECT_EQ(s.wheel_samples, 1U);
  EXPECT_EQ(s.late_samples, 0U) << "the IMU sample at 60 ms went before the wheels at 100 ms";
}

TEST(Fusion, InRealTimeTheDetectionsNeverHoldThePoseBackAndArePlacedFromThePoseAtTheirFrame) {
  auto rig = std::make_unique<RigOn<SteppedClock>>(ms(10'000));
  ASSERT_EQ(rig->config.fusion.max_sensor_latency_s, 0.1) << "the default bound, which the times below use";
  auto& clock = rig->clock;
  auto& bell = rig->bell;
  auto& wheels = rig->wheels;
  auto& detections = rig->detections;
  auto& snapshots = rig->snapshots;
  // Nothing from the IMU and the laser, which have not finished: they hold
  // the wheels back to 9.9 s. The detection stage has sent nothing either,
  // and holds nothing back.
  ASSERT_TRUE(wheels.ring.tryPush(wheel(9'450, 0, 0)));
  ASSERT_TRUE(wheels.ring.tryPush(wheel(9'600, 0, 0)));
  std::jthread t([&](const std::stop_token& st) { rig->fusion.run(st); });
  auto waitFor = [&](auto done) {
    FusionSnapshot s;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    do {
      bell.ring();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      s = *snapshots.read();
    } while (!done(s) && std::chrono::steady_clock::now() < deadline);
    return s;
  };
  FusionSnapshot s = waitFor([](const FusionSnapshot& v) { return v.wheel_samples >= 2; });
  EXPECT_EQ(s.wheel_samples, 2U) << "the detection stage, silent, does not hold the wheels";
  EXPECT_EQ(s.fused_until, ms(9'600));

  auto push = [&](int frame_ms) {
    hal::DetectionBatch batch;
    batch.header.sample_time = ms(frame_ms);
    batch.found = batch.count = 1;
    ASSERT_TRUE(detections.ring.tryPush(batch));
  };
  push(9'550);  // between two poses
  push(9'700);  // after the newest pose, while the motion inputs are past it (9.9 s)
  s = waitFor([](const FusionSnapshot& v) { return v.detection_batches >= 2; });
  EXPECT_EQ(s.detections_placed, 2U);
  EXPECT_EQ(s.late_samples, 0U);
  EXPECT_EQ(s.fused_until, ms(9'600)) << "a detection does not move the fused time";

  push(9'950);  // the motion inputs may still send samples before it
  ASSERT_TRUE(wheels.ring.tryPush(wheel(9'850, 0, 0)));
  s = waitFor([](const FusionSnapshot& v) { return v.wheel_samples >= 3; });
  EXPECT_EQ(s.wheel_samples, 3U) << "the wheels go on past a waiting detection";
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  s = *snapshots.read();
  EXPECT_EQ(s.detection_batches, 2U) << "the batch at 9.95 s waits for the pose at 9.95 s";
  clock.set(ms(10'100));  // the IMU and the laser have had their 100 ms
  s = waitFor([](const FusionSnapshot& v) { return v.detection_batches >= 3; });
  EXPECT_EQ(s.detections_placed, 3U) << "from the newest pose, 100 ms before the frame";

  push(9'000);  // older than every pose fusion keeps: late, and not placed
  s = waitFor([](const FusionSnapshot& v) { return v.detection_batches >= 4; });
  t.request_stop();
  bell.ring();
  t.join();
  EXPECT_EQ(s.detections_unplaced, 1U);
  EXPECT_EQ(s.late_by_input[kDetectionInput], 1U);
  EXPECT_EQ(s.late_by_input[kWheelInput] + s.late_by_input[kImuInput] + s.late_by_input[kLaserInput], 0U);
  EXPECT_NEAR(s.worst_lateness_ms, 850.0, 1e-6);
  EXPECT_EQ(s.fused_until, ms(9'850));
}

TEST(Fusion, ASimulationFusesEachDetectionBatchInLockstepFiftyMillisecondsAfterItsFrame) {
  auto rig = std::make_unique<Rig>();
  for (int i = 0; i <= 20; ++i) ASSERT_TRUE(rig->wheels.ring.tryPush(wheel(i * 10, 0, 0)));
  hal::DetectionBatch batch;
  batch.header.sample_time = ms(100);
  batch.found = 70;
  batch.count = hal::DetectionBatch::kMaxDetections;
  ASSERT_TRUE(rig->detections.ring.tryPush(batch));
  batch.header.sample_time = ms(190);  // its 50 ms reach past the last pose: placed from it
  batch.found = batch.count = 1;
  ASSERT_TRUE(rig->detections.ring.tryPush(batch));
  for (auto* p : {&rig->wheels.progress, &rig->imu.progress, &rig->laser.progress, &rig->detections.progress}) {
    p->finish();
  }
  const FusionSnapshot s = rig->runToEnd();
  EXPECT_EQ(s.detection_batches, 2U);
  EXPECT_EQ(s.detections_placed, hal::DetectionBatch::kMaxDetections + 1);
  EXPECT_EQ(s.detections_overflow, 70U - hal::DetectionBatch::kMaxDetections) << "counted, not lost silently";
  EXPECT_EQ(s.late_samples, 0U);
  EXPECT_EQ(s.fused_until, ms(200));
}

/// One person box of the visual people detector, calibrated.
hal::DetectionBatch personBatch(int t_ms, double u, double v, double height_px, float probability) {
  hal::DetectionBatch b;
  b.header.sample_time = ms(t_ms);
  b.source = hal::DetectionBatch::Source::kVisual;
  b.found = b.count = 1;
  hal::Detection& d = b.detections[0];
  d.kind = hal::Detection::Kind::kPerson;
  d.object_class = worldmodel::ObjectClass::kVictim;
  d.height_px = static_cast<float>(height_px);
  d.width_px = static_cast<float>(height_px / 2);
  d.x_px = static_cast<float>(u - height_px / 4);
  d.y_px = static_cast<float>(v - height_px / 2);
  d.center_x_px = static_cast<float>(u);
  d.center_y_px = static_cast<float>(v);
  d.probability = probability;
  return b;
}

TEST(Fusion, APersonSeenInFramesBecomesOneVictimWhereTheCameraPutsItAndFadesWhenNoLongerSeen) {
  auto rig = std::make_unique<Rig>();
  // The robot stands at the origin for 3 s.
  for (int i = 0; i <= 150; ++i) ASSERT_TRUE(rig->wheels.ring.tryPush(wheel(i * 20, 0, 0)));
  // A 1.7 m person 4 m ahead of the visual camera: the box prior's distance
  // (the people detector's box spans person_box_height_m).
  const hal::RobotDescription& robot = *rig->config.robot;
  const worldmodel::CameraModel& camera = robot.visual_camera.model;
  const double height_px = camera.fy * rig->config.world_model.person_box_height_m / 4.0;
  const double u = 350.0, v = 170.0;
  // Three sightings at s = 0.5 (lambda = s: no map, a plausible height).
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(rig->detections.ring.tryPush(personBatch(200 + 100 * k, u, v, height_px, 0.5F)));
  }
  // Then frames in which the detector finds nobody, the person still in view.
  for (int k = 0; k < 6; ++k) {
    hal::DetectionBatch empty = personBatch(1800 + 150 * k, u, v, height_px, 0.9F);
    empty.found = empty.count = 0;
    ASSERT_TRUE(rig->detections.ring.tryPush(empty));
  }
  for (auto* p : {&rig->wheels.progress, &rig->imu.progress, &rig->laser.progress, &rig->detections.progress}) {
    p->finish();
  }
  const FusionSnapshot s = rig->runToEnd();
  ASSERT_EQ(s.victims.size(), 1U) << "three sightings of one person are one victim";
  EXPECT_TRUE(s.hazmats.empty());
  const ObjectSummary& victim = s.victims[0];
  // Where the camera's ray through the box centre meets the prior's distance.
  const worldmodel::SensorMount& mount = robot.visual_camera.mount;
  const Eigen::Vector3d expected = mount.translation() + mount.rotation() * (4.0 * camera.ray(u, v));
  EXPECT_NEAR(victim.x_m, expected.x(), 0.05);
  EXPECT_NEAR(victim.y_m, expected.y(), 0.05);
  EXPECT_NEAR(victim.z_m, expected.z(), 0.05);
  EXPECT_NEAR(expected.x(), 4.1, 0.1) << "the test's own geometry";
  EXPECT_EQ(victim.hits[0], 3U);
  EXPECT_EQ(s.world_model_frames, 9U);
  EXPECT_EQ(s.hypotheses_box_distance, 3U) << "no laser: the box prior gives the distance";
  EXPECT_EQ(s.hypothesis_outcomes[static_cast<std::size_t>(worldmodel::HypothesisOutcome::kCreated)], 1U);
  EXPECT_EQ(s.hypothesis_outcomes[static_cast<std::size_t>(worldmodel::HypothesisOutcome::kUpdated)], 2U);
  // pi: 0.5, 0.75, 0.875 from the sightings; then each of the six frames
  // in view without it (all 0.5 s or more after the last sighting) takes
  // its odds times p_miss: 7 * p_miss^6 (0.85, the default: pi = 0.725).
  EXPECT_EQ(victim.misses[0], 6U);
  const double odds = 7.0 * std::pow(rig->config.world_model.visual_miss_probability, 6);
  EXPECT_NEAR(victim.confidence, odds / (1.0 + odds), 0.002);
  EXPECT_LT(victim.confidence, 0.875) << "it fades";
  EXPECT_GT(victim.covariance[0], 0.0);
  EXPECT_LT(victim.covariance[0], 1.0);
}

}  // namespace
}  // namespace usard::daemon
