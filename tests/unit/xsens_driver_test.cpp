// The Xsens MTi driver against the Xbus emulator: in virtual time for the
// protocol, the frames and the recoveries, and on a pty for the transport.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "manual_clock.hpp"
#include "usard/drivers/xsens/xsens_imu.hpp"
#include "usard/emulators/emulator_host.hpp"
#include "usard/emulators/xsens_device.hpp"
#include "usard/hal/publisher.hpp"
#include "virtual_transport.hpp"

namespace usard::drivers::xsens {
namespace {

using emulators::XsensDevice;
using emulators::XsensDeviceOptions;
using testing::ManualClock;
using testing::VirtualTransport;

struct XsensRig {
  explicit XsensRig(XsensDeviceOptions device_options = {}, XsensOptions imu_options = {})
      : device(std::move(device_options)),
        imu(
            [this]() -> Expected<std::unique_ptr<ByteTransport>> {
              auto t = std::make_unique<VirtualTransport>(device, clock, ++opens);
              transport = t.get();
              return std::unique_ptr<ByteTransport>(std::move(t));
            },
            imu_options, publisher) {
    clock.set(timeFromNanos(500 * 1'000'000'000LL));
    device.powerCycle(clock.now());
  }

  hal::StepResult runFor(Duration d) {
    const TimePoint end = clock.now() + d;
    hal::StepResult r = hal::StepResult::kOk;
    while (clock.now() < end && r == hal::StepResult::kOk) {
      r = imu.step(stop.get_token());
      hal::ImuSample s;
      while (stream.ring.tryPop(s)) samples.push_back(s);
    }
    return r;
  }

  /// Lets the device run alone (nobody reading) for `d`.
  void idle(Duration d) {
    std::vector<std::uint8_t> lost;
    clock.set(clock.now() + d);
    device.transmitDue(clock.now(), lost);
  }

  ManualClock clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::ImuSample> stream{1024, bell};
  hal::DeviceHealth health;
  hal::SensorPublisher<hal::ImuSample> publisher{hal::DeviceId::fromString("imu0"), stream, health, clock, 100.0};
  XsensDevice device;
  XsensImu imu;
  VirtualTransport* transport{nullptr};
  std::uint32_t opens{0};
  std::stop_source stop;
  std::vector<hal::ImuSample> samples;
};

double yawOf(const hal::ImuSample& s) {
  const auto& q = s.orientation_wxyz;
  return std::atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]));
}

double angleDiff(double a, double b) {
  return std::remainder(a - b, 2 * M_PI);
}

void expectUprightTurningSamples(const XsensRig& rig, double tolerance) {
  ASSERT_GT(rig.samples.size(), 50U);
  for (std::size_t i = 0; i < rig.samples.size(); i += 17) {
    const auto& s = rig.samples[i];
    const double t = toSeconds(s.header.sample_time - rig.samples.front().header.sample_time);
    const double yaw0 = yawOf(rig.samples.front());
    EXPECT_NEAR(angleDiff(yawOf(s), yaw0), std::remainder(0.3 * t, 2 * M_PI), 0.01) << i;
    EXPECT_NEAR(s.linear_acceleration_m_s2[2], 9.81, tolerance) << "specific force points up in FLU";
    EXPECT_NEAR(s.angular_velocity_rad_s[2], 0.3, tolerance) << "a counter-clockwise turn is +z in FLU";
    // North in the body frame, in microtesla.
    const double yaw = yawOf(s);
    EXPECT_NEAR(s.magnetic_field_ut[0], 50 * 0.4 * std::sin(yaw), 50 * tolerance) << i;
    EXPECT_NEAR(s.magnetic_field_ut[1], 50 * 0.4 * std::cos(yaw), 50 * tolerance) << i;
    EXPECT_NEAR(s.magnetic_field_ut[2], -50 * 0.9, 50 * tolerance) << i;
  }
}

TEST(XsensDriver, ConfiguresADeviceThatFloodsAndHidesItsAcknowledgement) {
  XsensDeviceOptions options;
  options.ignored_go_to_config = 3;
  XsensRig rig(options);
  rig.idle(std::chrono::seconds(1));  // nobody answered the WakeUp: it measures
  ASSERT_TRUE(rig.device.measuring());
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(2)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_EQ(rig.imu.state(), XsensImu::State::kMeasuring);
  EXPECT_GE(rig.imu.goToConfigSent(), 4U);
  EXPECT_FALSE(rig.imu.usesStoredOutputs());
  EXPECT_NE(rig.imu.identity().find("MTi-630"), std::string::npos) << rig.imu.identity();
  EXPECT_NE(rig.health.deviceInfo().find("firmware 1.12.4"), std::string::npos) << rig.health.deviceInfo();
  // The device now sends what the driver asked for.
  ASSERT_EQ(rig.device.outputs().size(), 7U);
  EXPECT_EQ(rig.device.outputs()[2], (std::pair<std::uint16_t, std::uint16_t>{0x2010, 100}));
  EXPECT_GT(rig.samples.size(), 150U);
  expectUprightTurningSamples(rig, 1e-3);
  EXPECT_EQ(rig.health.errors.load(), 0U);
}

TEST(XsensDriver, AcknowledgesTheWakeUpOfADeviceThatJustBooted) {
  XsensRig rig;
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_EQ(rig.imu.state(), XsensImu::State::kMeasuring);
  const auto commands = rig.transport->commands();
  bool acked = false;
  for (const auto& c : commands) acked = acked || (c.size() >= 3 && static_cast<std::uint8_t>(c[2]) == mid::kWakeUpAck);
  EXPECT_TRUE(acked);
  EXPECT_GT(rig.samples.size(), 50U);
}

TEST(XsensDriver, NedAndNwuFramesAndEveryPrecisionComeOutInEnu) {
  for (const std::uint16_t frame : {std::uint16_t{0x4}, std::uint16_t{0x8}, std::uint16_t{0x0}}) {
    for (std::uint16_t precision = 0; precision < 4; ++precision) {
      if (frame == 0x8 && precision > 0) continue;
      XsensDeviceOptions options;
      options.frame_bits = frame;
      options.precision = precision;
      XsensRig rig(options);
      ASSERT_TRUE(rig.imu.open());
      ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
      SCOPED_TRACE(::testing::Message() << "frame bits " << frame << " precision " << precision);
      if (frame == 0x8) {
        // The emulator sends ENU values under the NWU bits: the driver turns
        // them by 90 degrees about up, so only the yaw moves.
        ASSERT_GT(rig.samples.size(), 10U);
        XsensRig enu;
        ASSERT_TRUE(enu.imu.open());
        ASSERT_EQ(enu.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
        EXPECT_NEAR(angleDiff(yawOf(rig.samples.back()), yawOf(enu.samples.back())), M_PI / 2, 1e-3);
        continue;
      }
      expectUprightTurningSamples(rig, precision == 0 ? 1e-3 : 1e-5);
    }
  }
}

TEST(XsensDriver, AModelThatLacksRequestsIsUsedWithWhatItHas) {
  XsensDeviceOptions options;
  options.unsupported = {mid::kReqProductCode, mid::kSetOutputConfiguration};
  XsensRig rig(options);
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_EQ(rig.imu.state(), XsensImu::State::kMeasuring);
  EXPECT_TRUE(rig.imu.usesStoredOutputs());
  EXPECT_EQ(rig.imu.deviceErrors(), 2U);
  EXPECT_NE(rig.health.deviceInfo().find("stored outputs"), std::string::npos) << rig.health.deviceInfo();
  EXPECT_NE(rig.health.lastError().find("0x04"), std::string::npos);
  EXPECT_GT(rig.samples.size(), 50U);
}

TEST(XsensDriver, OverflowErrorsAndLostSamplesAreCountedAndTheStreamGoesOn) {
  XsensRig rig;
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk);
  rig.device.injectOverflow();
  rig.device.dropSamples(7);
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk);
  EXPECT_EQ(rig.imu.lostSamples(), 7U);
  EXPECT_EQ(rig.health.drops.load(), 7U);
  EXPECT_NE(rig.health.lastError().find("0x29: more data than the link can carry"), std::string::npos)
      << rig.health.lastError();
  EXPECT_EQ(rig.imu.state(), XsensImu::State::kMeasuring);
}

TEST(XsensDriver, SampleTimeFineAndThePacketCounterWrapWithoutAGap) {
  XsensDeviceOptions options;
  options.sample_time_fine_start = 0xFFFFFFFFU - 5'000;  // wraps after 0.5 s
  options.packet_counter_start = 65'500;
  XsensRig rig(options);
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(2)), hal::StepResult::kOk);
  ASSERT_GT(rig.samples.size(), 150U);
  for (std::size_t i = 1; i < rig.samples.size(); ++i) {
    EXPECT_EQ(rig.samples[i].header.device_time_ns - rig.samples[i - 1].header.device_time_ns, 10'000'000) << i;
  }
  EXPECT_GT(rig.samples.back().header.device_time_ns, std::int64_t{0xFFFFFFFF} * 100'000);
  EXPECT_EQ(rig.imu.lostSamples(), 0U);
}

TEST(XsensDriver, BurstyDeliveryIsTakenOutOfTheSampleTimes) {
  XsensDeviceOptions options;
  options.burst_period = std::chrono::milliseconds(16);  // an FTDI latency timer at its default
  options.clock_drift_ppm = 40;
  XsensRig rig(options);
  ASSERT_TRUE(rig.imu.open());
  // Arrivals on a 16 ms grid make the envelope a sawtooth of 2 ms teeth,
  // 50 s long at this drift: the 60 s window must hold a whole tooth.
  ASSERT_EQ(rig.runFor(std::chrono::seconds(150)), hal::StepResult::kOk);
  ASSERT_GT(rig.samples.size(), 14'900U);
  // Each stamp against the sample's true time, less the constant latency.
  std::vector<double> errors_ms;
  for (std::size_t i = 6000; i < rig.samples.size(); ++i) {
    const auto k = static_cast<std::uint64_t>(rig.samples[i].header.device_time_ns / 10'000'000);
    errors_ms.push_back(toSeconds(rig.samples[i].header.sample_time - rig.device.sampleTime(k)) * 1e3);
  }
  std::vector<double> sorted = errors_ms;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  double worst = 0;
  for (double e : errors_ms) worst = std::max(worst, std::abs(e - median));
  std::printf("16 ms bursts: stamp error around its median %.3f ms at most %.3f ms; drift %.2f ppm\n", median, worst,
              rig.imu.clockMapper().driftPpm());
  EXPECT_LT(worst, 2.5) << "arrivals scatter over 16 ms; the stamps must not";
  EXPECT_NEAR(rig.health.clock_drift_ppm.load(), -40, 25);
}

TEST(XsensDriver, SilenceIsAStallAndAResetWhileMeasuringFailsTheSession) {
  XsensRig rig;
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk);
  rig.device.setSilent(true);
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("stalled"), std::string::npos) << rig.health.lastError();
  rig.device.setSilent(false);
  rig.imu.close();
  // Silent device keeps flooding? It was only quiet; open again.
  ASSERT_TRUE(rig.imu.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  rig.device.powerCycle(rig.clock.now());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("reset itself"), std::string::npos) << rig.health.lastError();
}

TEST(XsensDriver, AWedgedDeviceThatNeverAcknowledgesIsReported) {
  XsensDeviceOptions options;
  options.ignored_go_to_config = 1000;
  XsensRig rig(options);
  rig.idle(std::chrono::seconds(1));
  ASSERT_TRUE(rig.imu.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(5)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("power cycle"), std::string::npos) << rig.health.lastError();
  EXPECT_EQ(rig.imu.goToConfigSent(), 30U);
}

TEST(XsensDriverOnAPty, StreamsThenSurvivesUnplugAndReplug) {
  const std::string link =
      (std::filesystem::temp_directory_path() / ("usard-xsens-" + std::to_string(::getpid()))).string();
  auto host = emulators::EmulatorHost::start(emulators::EmulatorHost::Link::kPty,
                                             std::make_unique<XsensDevice>(XsensDeviceOptions{}), link);
  ASSERT_TRUE(host) << host.error().message;
  (*host)->withDevice([](emulators::ByteDevice& d, TimePoint now) { d.powerCycle(now); });
  hal::MonotonicClock clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::ImuSample> stream{1024, bell};
  hal::DeviceHealth health;
  hal::SensorPublisher<hal::ImuSample> publisher{hal::DeviceId::fromString("imu0"), stream, health, clock, 100.0};
  XsensImu imu(
      [&]() -> Expected<std::unique_ptr<ByteTransport>> {
        auto t = openSerialPort(link, 921600);
        if (!t) return fail(t.error());
        return std::unique_ptr<ByteTransport>(std::move(*t));
      },
      {}, publisher);
  std::stop_source stop;
  std::size_t samples = 0;
  const auto runFor = [&](Duration d) {
    const auto end = std::chrono::steady_clock::now() + d;
    hal::StepResult r = hal::StepResult::kOk;
    while (std::chrono::steady_clock::now() < end && r == hal::StepResult::kOk) {
      r = imu.step(stop.get_token());
      hal::ImuSample s;
      while (stream.ring.tryPop(s)) ++samples;
    }
    return r;
  };
  ASSERT_TRUE(imu.open());
  EXPECT_EQ(runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << health.lastError();
  EXPECT_GT(samples, 50U);
  (*host)->unplug();
  EXPECT_EQ(runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  imu.close();
  EXPECT_FALSE(imu.open());
  ASSERT_TRUE((*host)->replug());
  ASSERT_TRUE(imu.open());
  const std::size_t before = samples;
  EXPECT_EQ(runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << health.lastError();
  EXPECT_GT(samples, before + 40);
}

}  // namespace
}  // namespace usard::drivers::xsens
