// The Hokuyo driver (session, laser device, transports) against the SCIP
// emulator: in virtual time for the protocol and its recoveries, and on a
// real pty and loopback TCP for the transports, unplug and replug.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <thread>

#include "manual_clock.hpp"
#include "usard/drivers/hokuyo/hokuyo_laser.hpp"
#include "usard/emulators/emulator_host.hpp"
#include "usard/emulators/scip_device.hpp"
#include "usard/hal/publisher.hpp"
#include "virtual_transport.hpp"

namespace usard::drivers::hokuyo {
namespace {

using emulators::ScipDevice;
using emulators::ScipDeviceOptions;
using testing::ManualClock;
using testing::VirtualTransport;

constexpr std::int64_t kMs = 1'000'000;

// A laser device on a virtual link to an emulated sensor.
struct VirtualRig {
  explicit VirtualRig(ScipDeviceOptions device_options = {}, ScipSessionOptions session_options = {})
      : device(std::move(device_options)),
        laser(
            "hokuyo-serial",
            [this]() -> Expected<std::unique_ptr<ByteTransport>> {
              if (unplugged) return fail(Error::unavailable("virtual: no such device"));
              auto t = std::make_unique<VirtualTransport>(device, clock, ++opens);
              transport = t.get();
              return std::unique_ptr<ByteTransport>(std::move(t));
            },
            std::move(session_options), publisher) {
    clock.set(timeFromNanos(1000 * 1'000'000'000LL));
    device.powerCycle(clock.now());  // the sensor is switched on as the test starts
  }

  /// Steps the laser until `d` of virtual time has passed or it fails.
  hal::StepResult runFor(Duration d) {
    const TimePoint end = clock.now() + d;
    hal::StepResult r = hal::StepResult::kOk;
    while (clock.now() < end && r == hal::StepResult::kOk) {
      r = laser.step(stop.get_token());
      hal::LaserScan s;
      while (stream.ring.tryPop(s)) scans.push_back(s);
    }
    return r;
  }

  ManualClock clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::LaserScan> stream{256, bell};
  hal::DeviceHealth health;
  hal::SensorPublisher<hal::LaserScan> publisher{hal::DeviceId::fromString("laser0"), stream, health, clock, 40.0};
  ScipDevice device;
  HokuyoLaser laser;
  VirtualTransport* transport{nullptr};
  std::uint32_t opens{0};
  bool unplugged{false};
  std::stop_source stop;
  std::vector<hal::LaserScan> scans;
};

TEST(HokuyoDriver, HandshakeThenStreamsAUtmScanWithItsGeometry) {
  VirtualRig rig;
  ASSERT_TRUE(rig.laser.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(2)), hal::StepResult::kOk);
  const auto* session = rig.laser.session();
  ASSERT_EQ(session->state(), ScipSession::State::kStreaming);
  EXPECT_NE(session->identity().find("UTM-30LX"), std::string::npos) << session->identity();
  EXPECT_NE(rig.health.deviceInfo().find("serial H0000042,"), std::string::npos) << rig.health.deviceInfo();
  // The start-up order of the reference drivers, and no query after MD.
  const auto commands = rig.transport->commands();
  ASSERT_GE(commands.size(), 9U);
  EXPECT_EQ(commands[0], "QT\n");
  EXPECT_EQ(commands[1], "RS\n");
  EXPECT_EQ(commands[2], "VV\n");
  EXPECT_EQ(commands[3], "PP\n");
  EXPECT_EQ(commands[4], "II\n");
  EXPECT_EQ(commands[5], "TM0\n");
  EXPECT_EQ(commands[commands.size() - 2], "BM\n");
  EXPECT_EQ(commands.back(), "MD0000108001000\n");
  EXPECT_NE(session->identity().find("status: "), std::string::npos) << "II's sensor status: " << session->identity();
  EXPECT_EQ(std::count(commands.begin(), commands.end(), "TM1\n"), 10);

  ASSERT_GE(rig.scans.size(), 70U);  // 40 Hz
  const hal::LaserScan& scan = rig.scans.back();
  EXPECT_EQ(scan.beam_count, 1081U);
  EXPECT_NEAR(scan.angle_min_rad, -135.0 * M_PI / 180, 1e-6);
  EXPECT_NEAR(scan.angle_increment_rad, 0.25 * M_PI / 180, 1e-7);
  EXPECT_NEAR(scan.scan_time_s, 0.025, 1e-9);
  EXPECT_NEAR(scan.time_increment_s, 0.025 / 1440, 1e-9);
  EXPECT_FLOAT_EQ(scan.range_max_m, 30.0F);
  int no_returns = 0;
  for (std::uint32_t i = 0; i < scan.beam_count; ++i) {
    const std::uint32_t mm = ScipDevice::rangeAt(i, emulators::utm30lx());
    if (mm < 23) {
      EXPECT_TRUE(std::isinf(scan.ranges[i])) << "an in-data error code is no return, beam " << i;
      ++no_returns;
    } else {
      EXPECT_FLOAT_EQ(scan.ranges[i], static_cast<float>(mm) * 1e-3F) << i;
    }
  }
  EXPECT_GT(no_returns, 5);
  EXPECT_EQ(rig.health.errors.load(), 0U);
}

TEST(HokuyoDriver, MapsTheDriftingSensorClockOntoTheDaemonsWithinAMillisecond) {
  ScipDeviceOptions options;
  options.clock_drift_ppm = 80;
  VirtualRig rig(options);
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(30)), hal::StepResult::kOk);
  const auto& sent = rig.device.sentScans();
  ASSERT_GT(rig.scans.size(), 1100U);
  const double step_s = 0.025 / 1440;
  double worst_ms = 0;
  double sum_ms = 0;
  std::size_t checked = 0;
  for (const auto& scan : rig.scans) {
    // After 12 s the latency from the round trips is fixed.
    if (scan.header.sample_time < rig.scans.front().header.sample_time + std::chrono::seconds(12)) continue;
    const auto stamp = static_cast<std::uint32_t>((scan.header.device_time_ns / kMs) & 0xFFFFFF);
    const auto it = std::find_if(sent.begin(), sent.end(), [&](const auto& s) { return s.stamp_ms == stamp; });
    ASSERT_NE(it, sent.end());
    const double error_ms = toSeconds(scan.header.sample_time - it->step0) * 1e3;  // first step is 0
    worst_ms = std::max(worst_ms, std::abs(error_ms));
    sum_ms += error_ms;
    ++checked;
  }
  (void)step_s;
  std::printf(
      "80 ppm sensor: %zu scans checked, mean stamp error %.3f ms, worst %.3f ms, drift %.2f ppm, latency %.3f ms\n",
      checked, sum_ms / static_cast<double>(checked), worst_ms, rig.health.clock_drift_ppm.load(),
      rig.health.clock_latency_ms.load());
  EXPECT_GT(checked, 600U);
  EXPECT_LT(worst_ms, 0.75) << "a 1 ms tick leaves 0.5 ms unknown";
  EXPECT_TRUE(rig.laser.session()->latencyFromRoundTrips());
  EXPECT_EQ(rig.health.clock_source.load(), hal::ClockSource::kRoundTrips);
  // h - d falls as the sensor's crystal runs fast.
  EXPECT_NEAR(rig.health.clock_drift_ppm.load(), -80, 5);
}

TEST(HokuyoDriver, AnOldUrgInScip11IsSwitchedToScip20) {
  ScipDeviceOptions options;
  options.model = emulators::urg04lx();
  VirtualRig rig(options);
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(2)), hal::StepResult::kOk);
  const auto commands = rig.transport->commands();
  ASSERT_GE(commands.size(), 3U);
  EXPECT_EQ(commands[0], "QT\n");
  EXPECT_EQ(commands[1], "SCIP2.0\n");
  EXPECT_EQ(commands[2], "QT\n");
  ASSERT_GE(rig.scans.size(), 15U);  // 10 Hz
  EXPECT_EQ(rig.scans.back().beam_count, 725U - 44U + 1U);
  EXPECT_NEAR(rig.scans.back().angle_min_rad, (44.0 - 384.0) * 2 * M_PI / 1024, 1e-6);
}

TEST(HokuyoDriver, ScansKeepTheirOrderAcrossThe24BitWrap) {
  ScipDeviceOptions options;
  options.clock_start_ms = (1U << 24) - 3000;
  ScipSessionOptions session;
  session.reset_on_start = false;  // RS would restart the sensor clock at 0, far from the wrap
  VirtualRig rig(options, session);
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(8)), hal::StepResult::kOk);
  ASSERT_GT(rig.scans.size(), 250U);
  bool crossed = false;
  for (std::size_t i = 1; i < rig.scans.size(); ++i) {
    const auto& a = rig.scans[i - 1].header;
    const auto& b = rig.scans[i].header;
    EXPECT_NEAR(static_cast<double>(b.device_time_ns - a.device_time_ns) / kMs, 25.0, 1.0) << i;
    EXPECT_NEAR(toSeconds(b.sample_time - a.sample_time), 0.025, 0.0015) << i;
    crossed = crossed || b.device_time_ns >= (std::int64_t{1} << 24) * kMs;
  }
  EXPECT_TRUE(crossed);
  EXPECT_EQ(rig.health.clock_jumps.load(), 0U);
}

TEST(HokuyoDriver, ASilentSensorIsAStallAfterThreePeriods) {
  VirtualRig rig;
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  rig.device.setSilent(true);
  const TimePoint silenced = rig.clock.now();
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  const double after_ms = toSeconds(rig.clock.now() - silenced) * 1e3;
  EXPECT_GT(after_ms, 60.0);
  EXPECT_LT(after_ms, 160.0);
  EXPECT_NE(rig.health.lastError().find("stalled"), std::string::npos) << rig.health.lastError();

  // The runner re-opens; the sensor is still silent: no answer to QT.
  rig.laser.close();
  ASSERT_TRUE(rig.laser.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(2)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("no answer to QT"), std::string::npos) << rig.health.lastError();

  // It speaks again: the next open streams.
  rig.device.setSilent(false);
  rig.laser.close();
  ASSERT_TRUE(rig.laser.open());
  const std::size_t before = rig.scans.size();
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_GT(rig.scans.size(), before + 20);
}

TEST(HokuyoDriver, FaultStatusesAreCountedUntilTheSensorRecoversOrTheBudgetIsSpent) {
  VirtualRig rig;
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  rig.device.injectStatus("50", 10);
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_EQ(rig.laser.session()->faultStatuses(), 10U);
  EXPECT_GE(rig.health.drops.load(), 10U);
  EXPECT_EQ(rig.laser.session()->state(), ScipSession::State::kStreaming);

  rig.device.injectStatus("55", 100);  // a motor fault that persists
  EXPECT_EQ(rig.runFor(std::chrono::seconds(3)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("bad scans in a row"), std::string::npos) << rig.health.lastError();
  EXPECT_NE(rig.health.lastError().find("hardware trouble"), std::string::npos) << rig.health.lastError();
}

TEST(HokuyoDriver, GarbageAndATruncatedScanCostOnlyThoseScans) {
  VirtualRig rig;
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  const std::size_t before = rig.scans.size();
  rig.device.injectGarbage(std::string("\x00\xff\x13garbage\n\n", 13));
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(200)), hal::StepResult::kOk);
  rig.device.truncateNextScan(700);
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(800)), hal::StepResult::kOk);
  // One second of scans, less the truncated one and the one it ran into.
  EXPECT_GE(rig.scans.size() - before, 36U);
  EXPECT_LE(rig.scans.size() - before, 39U);
  EXPECT_GE(rig.health.errors.load(), 1U);
  EXPECT_GE(rig.laser.session()->badScans(), 1U);
  EXPECT_EQ(rig.laser.session()->state(), ScipSession::State::kStreaming);
}

TEST(HokuyoDriver, AStreamLeftRunningIsStoppedAndItsScansDiscarded) {
  VirtualRig rig;
  // Someone left the sensor streaming (a crashed earlier run).
  const std::string md = "MD0000108001000\n";
  rig.device.receive({reinterpret_cast<const std::uint8_t*>(md.data()), md.size()}, rig.clock.now());
  rig.clock.set(rig.clock.now() + std::chrono::milliseconds(110));
  // Scans are due now; the driver opens in the middle of them.
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_EQ(rig.laser.session()->state(), ScipSession::State::kStreaming);
  EXPECT_GT(rig.laser.session()->ignoredReplies(), 0U) << "the old stream's scans were seen and dropped";
  EXPECT_GT(rig.scans.size(), 20U);
}

TEST(HokuyoDriver, StepsOutsideTheSensorAreAConfigErrorWithTheRange) {
  ScipSessionOptions options;
  options.last_step = 2000;
  VirtualRig rig({}, options);
  ASSERT_TRUE(rig.laser.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("outside the sensor's 0..1080"), std::string::npos) << rig.health.lastError();

  ScipSessionOptions bad;
  bad.measurement = "GD";
  VirtualRig rig2({}, bad);
  const auto opened = rig2.laser.open();
  ASSERT_FALSE(opened);
  EXPECT_NE(opened.error().message.find("not MD, ME or MS"), std::string::npos);
}

TEST(HokuyoDriver, IntensityClustersAndNoRoundTrips) {
  ScipSessionOptions options;
  options.measurement = "ME";
  options.cluster = 3;
  options.first_step = 100;
  options.last_step = 999;
  options.time_sync_round_trips = 0;
  VirtualRig rig({}, options);
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  ASSERT_FALSE(rig.scans.empty());
  const auto& scan = rig.scans.back();
  EXPECT_EQ(scan.beam_count, 300U);
  EXPECT_NEAR(scan.angle_min_rad, (101.0 - 540.0) * 0.25 * M_PI / 180, 1e-6);
  EXPECT_NEAR(scan.angle_increment_rad, 0.75 * M_PI / 180, 1e-7);
  EXPECT_FLOAT_EQ(scan.intensities[0], 1000.0F + 100.0F);
  EXPECT_FALSE(rig.laser.session()->latencyFromRoundTrips());
  EXPECT_EQ(rig.health.clock_source.load(), hal::ClockSource::kStream);
  // The latency then comes from the geometry: the scan leaves after step 1000.
  EXPECT_NEAR(rig.health.clock_latency_ms.load(), 25.0 * 1000 / 1440, 1e-6);
}

TEST(HokuyoDriver, AHungUpLinkFailsTheStepAndAMissingDeviceFailsTheOpen) {
  VirtualRig rig;
  ASSERT_TRUE(rig.laser.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk);
  rig.transport->hangUp();
  EXPECT_EQ(rig.runFor(std::chrono::milliseconds(100)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("hung up"), std::string::npos);
  rig.laser.close();
  rig.unplugged = true;
  const auto opened = rig.laser.open();
  ASSERT_FALSE(opened);
  EXPECT_NE(opened.error().message.find("no such device"), std::string::npos);
}

// ---- real file descriptors --------------------------------------------------

std::string tempLink(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string(name) + "-" + std::to_string(::getpid()))).string();
}

struct RealRig {
  RealRig(emulators::EmulatorHost::Link link, ScipDeviceOptions options, std::string path)
      : laser(
            link == emulators::EmulatorHost::Link::kPty ? "hokuyo-serial" : "hokuyo-tcp",
            [this, link]() -> Expected<std::unique_ptr<ByteTransport>> {
              if (link == emulators::EmulatorHost::Link::kPty) {
                auto t = openSerialPort(host->endpoint());
                if (!t) return fail(t.error());
                return std::unique_ptr<ByteTransport>(std::move(*t));
              }
              auto t = connectTcp(host->endpoint(), std::chrono::milliseconds(500));
              if (!t) return fail(t.error());
              return std::unique_ptr<ByteTransport>(std::move(*t));
            },
            {}, publisher) {
    auto started = emulators::EmulatorHost::start(link, std::make_unique<ScipDevice>(options), path);
    EXPECT_TRUE(started) << (started ? "" : started.error().message);
    if (started) host = std::move(*started);
  }

  hal::StepResult runFor(Duration d) {
    const auto end = std::chrono::steady_clock::now() + d;
    hal::StepResult r = hal::StepResult::kOk;
    while (std::chrono::steady_clock::now() < end && r == hal::StepResult::kOk) {
      r = laser.step(stop.get_token());
      hal::LaserScan s;
      while (stream.ring.tryPop(s)) ++scans;
    }
    return r;
  }

  hal::MonotonicClock clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::LaserScan> stream{256, bell};
  hal::DeviceHealth health;
  hal::SensorPublisher<hal::LaserScan> publisher{hal::DeviceId::fromString("laser0"), stream, health, clock, 40.0};
  std::unique_ptr<emulators::EmulatorHost> host;
  HokuyoLaser laser;
  std::stop_source stop;
  std::size_t scans{0};
};

TEST(HokuyoDriverOnAPty, StreamsThenSurvivesUnplugAndReplugBehindTheSameLink) {
  RealRig rig(emulators::EmulatorHost::Link::kPty, {}, tempLink("usard-hokuyo"));
  ASSERT_TRUE(rig.host);
  ASSERT_TRUE(rig.laser.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_GT(rig.scans, 20U);

  // A second opener is refused while the driver holds the port.
  const auto second = openSerialPort(rig.host->endpoint());
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("already in use"), std::string::npos) << second.error().message;

  rig.host->unplug();
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("unplugged"), std::string::npos) << rig.health.lastError();
  rig.laser.close();
  const auto missing = rig.laser.open();
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("no such device"), std::string::npos) << missing.error().message;

  ASSERT_TRUE(rig.host->replug());
  ASSERT_TRUE(rig.laser.open());
  const std::size_t before = rig.scans;
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_GT(rig.scans, before + 20);
}

TEST(HokuyoDriverOnTcp, StreamsAUstThenRecoversFromAConnectionReset) {
  RealRig rig(emulators::EmulatorHost::Link::kTcp, {.model = emulators::ust10lx()}, {});
  ASSERT_TRUE(rig.host);
  ASSERT_TRUE(rig.laser.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_GT(rig.scans, 20U);
  EXPECT_NE(rig.health.deviceInfo().find("UST-10LX"), std::string::npos);

  rig.host->resetConnection();
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  rig.laser.close();
  ASSERT_TRUE(rig.laser.open());
  const std::size_t before = rig.scans;
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk);
  EXPECT_GT(rig.scans, before + 20);
  EXPECT_EQ(rig.host->connections(), 2U);

  rig.host->unplug();
  rig.laser.close();
  const auto refused = rig.laser.open();
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("cannot connect"), std::string::npos) << refused.error().message;
}

}  // namespace
}  // namespace usard::drivers::hokuyo
