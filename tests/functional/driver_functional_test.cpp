// Real drivers inside the daemon, against emulated devices served from this
// test process: the bench configuration without the bench.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <thread>

#include "daemon_process.hpp"
#include "usard/emulators/emulator_host.hpp"
#include "usard/emulators/scip_device.hpp"
#include "usard/testing/files.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;

// config/sim.yaml in real mode with the laser on a Hokuyo driver.
std::string benchConfig(const std::string& laser_block) {
  std::string s = shippedConfigText("config/sim.yaml");
  const auto replace = [&](const std::string& from, const std::string& to) {
    const auto pos = s.find(from);
    if (pos == std::string::npos) throw std::runtime_error("config/sim.yaml lacks: " + from);
    s.replace(pos, from.size(), to);
  };
  replace("mode: sim", "mode: real");
  replace("scenario: scenarios/", "scenario: " + sourcePath("config/scenarios/").string());
  replace("duration_s: 225", "duration_s: 0");
  replace("  laser:\n    backend: sim\n    id: laser0\n    rate_hz: 40\n", laser_block);
  return s;
}

std::string writeConfig(const TempDir& dir, const std::string& text) {
  const std::string path = dir.path() + "/bench.yaml";
  std::ofstream(path) << text;
  return path;
}

nlohmann::json laserStatus(const DaemonProcess& d) {
  const auto reply = d.request({{"cmd", "status"}});
  if (!reply || !reply->contains("result")) return {};
  return reply->at("result").at("devices").at("laser");
}

TEST(DriverFunctional, AHokuyoOverTcpStreamsIntoTheDaemonWithItsClockMapped) {
  emulators::ScipDeviceOptions sensor;
  sensor.clock_drift_ppm = 60;
  auto host = emulators::EmulatorHost::start(emulators::EmulatorHost::Link::kTcp,
                                             std::make_unique<emulators::ScipDevice>(sensor));
  ASSERT_TRUE(host) << host.error().message;
  TempDir dir;
  DaemonProcess::Options options;
  options.config = writeConfig(dir, benchConfig("  laser:\n    backend: hokuyo-tcp\n    id: laser0\n    endpoint: " +
                                                (*host)->endpoint() + "\n    required: true\n    rate_hz: 40\n"));
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  nlohmann::json laser;
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(100ms);
    laser = laserStatus(d);
    if (!laser.is_null() && laser.at("clock").is_object() && !laser.at("clock").at("drift_ppm").is_null() &&
        laser.at("samples").get<int>() > 150)
      break;
  }
  ASSERT_FALSE(laser.is_null()) << d.stderrText();
  std::printf("laser status: %s\n", laser.dump().c_str());
  EXPECT_EQ(laser.at("backend"), "hokuyo-tcp");
  EXPECT_EQ(laser.at("state"), "streaming") << laser.dump();
  EXPECT_GT(laser.at("samples").get<int>(), 150) << laser.dump();
  EXPECT_NEAR(laser.at("rate_hz").get<double>(), 40.0, 4.0) << laser.dump();
  EXPECT_NE(laser.at("device_info").get<std::string>().find("UTM-30LX"), std::string::npos) << laser.dump();
  ASSERT_TRUE(laser.at("clock").is_object()) << laser.dump();
  EXPECT_EQ(laser.at("clock").at("source"), "round-trips") << laser.dump();
  ASSERT_FALSE(laser.at("clock").at("drift_ppm").is_null()) << laser.dump();
  // A loaded machine adds scheduling delay to the arrivals: wide bounds.
  EXPECT_NEAR(laser.at("clock").at("drift_ppm").get<double>(), -60.0, 200.0) << laser.dump();
  EXPECT_EQ(laser.at("errors").get<int>(), 0) << laser.dump();

  // usarctl shows the laser.
  const CommandResult ctl = d.usarctl({"status"});
  EXPECT_EQ(ctl.exit_code, 0) << ctl.err;
  EXPECT_NE(ctl.out.find("hokuyo-tcp"), std::string::npos) << ctl.out;
  EXPECT_NE(ctl.out.find("device: UTM-30LX, serial H0000042"), std::string::npos) << ctl.out;
  EXPECT_NE(ctl.out.find("ms latency (round-trips), 0 jumps"), std::string::npos) << ctl.out;

  // The sensor's connection drops: the laser reconnects, the rest carries on.
  (*host)->resetConnection();
  int samples_before = laser.at("samples").get<int>();
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(100ms);
    laser = laserStatus(d);
    if (laser.at("reconnects").get<int>() >= 1 && laser.at("samples").get<int>() > samples_before + 40) break;
  }
  EXPECT_GE(laser.at("reconnects").get<int>(), 1) << laser.dump();
  EXPECT_GT(laser.at("samples").get<int>(), samples_before + 40) << laser.dump();
  EXPECT_EQ(laser.at("state"), "streaming") << laser.dump();
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0) << d.stderrText();
}

TEST(DriverFunctional, ARequiredDeviceThatIsMissingStopsTheStartAnOptionalOneDegrades) {
  TempDir dir;
  // Port 1 on loopback: nothing listens, the connection is refused.
  const std::string laser = "  laser:\n    backend: hokuyo-tcp\n    id: laser0\n    endpoint: 127.0.0.1:1\n";
  {
    const std::string config = writeConfig(dir, benchConfig(laser + "    required: true\n    rate_hz: 40\n"));
    TempDir out;
    const CommandResult run = runCommand(
        {USARD_BIN, "--config", config, "--outputs", out.path(), "--socket", out.path() + "/usard.sock"}, 30s);
    EXPECT_EQ(run.exit_code, 69) << run.err;
    EXPECT_NE(run.err.find("required device missing: laser (hokuyo-tcp at 127.0.0.1:1)"), std::string::npos) << run.err;
    EXPECT_NE(run.err.find("cannot connect"), std::string::npos) << run.err;
  }
  DaemonProcess::Options options;
  options.config = writeConfig(dir, benchConfig(laser + "    rate_hz: 40\n"));
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(2s);
  const auto reply = d.request({{"cmd", "status"}});
  ASSERT_TRUE(reply.has_value());
  const auto& devices = reply->at("result").at("devices");
  EXPECT_EQ(devices.at("laser").at("state"), "error") << devices.dump();
  EXPECT_NE(devices.at("laser").at("last_error").get<std::string>().find("cannot connect"), std::string::npos);
  EXPECT_EQ(devices.at("imu").at("state"), "streaming") << devices.dump();
  EXPECT_EQ(devices.at("wheel_encoders").at("state"), "streaming") << devices.dump();
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0) << d.stderrText();
}

TEST(DriverFunctional, CamerasThatAreNotThereAreReportedByName) {
  TempDir dir;
  const std::string laser = "  laser:\n    backend: sim\n    id: laser0\n    rate_hz: 40\n";
  std::string config = benchConfig(laser);
  const auto replace = [&](const std::string& from, const std::string& to) {
    const auto pos = config.find(from);
    ASSERT_NE(pos, std::string::npos) << from;
    config.replace(pos, from.size(), to);
  };
  replace("  visual_camera:\n    backend: sim\n",
          "  visual_camera:\n    backend: v4l2\n    endpoint: /dev/v4l/by-id/usb-none-video-index0\n"
          "    required: true\n");
  replace("  thermal_camera:\n    backend: sim\n",
          "  thermal_camera:\n    backend: lepton-uvc\n    endpoint: usb:any\n    required: true\n");
  TempDir out;
  const CommandResult run = runCommand({USARD_BIN, "--config", writeConfig(dir, config), "--outputs", out.path(),
                                        "--socket", out.path() + "/usard.sock"},
                                       30s);
  EXPECT_EQ(run.exit_code, 69) << run.err;
  EXPECT_NE(run.err.find("required device missing: visual_camera (v4l2 at /dev/v4l/by-id/usb-none-video-index0)"),
            std::string::npos)
      << run.err;
  EXPECT_NE(run.err.find("unplugged?"), std::string::npos) << run.err;
  // libuvc finds no PureThermal board (or, with no USB at all, cannot start).
  EXPECT_NE(run.err.find("required device missing: thermal_camera (lepton-uvc at usb:any)"), std::string::npos)
      << run.err;
  EXPECT_TRUE(run.err.find("no PureThermal board") != std::string::npos ||
              run.err.find("uvc_init") != std::string::npos)
      << run.err;
}

}  // namespace
}  // namespace usard::testing
