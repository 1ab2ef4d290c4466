// The CANopen wheel driver against emulated drives, over an AF_UNIX
// SOCK_SEQPACKET socket pair carrying struct can_frame: the read and write
// code the SocketCAN transport uses on the robot.
#include <gtest/gtest.h>

#include <linux/can.h>
#include <linux/can/error.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include "usard/drivers/canopen/canopen_wheels.hpp"
#include "usard/emulators/canopen_node.hpp"
#include "usard/hal/publisher.hpp"

namespace usard::drivers::canopen {
namespace {

using emulators::CanBusHost;
using emulators::CanopenNode;
using emulators::CanopenNodeOptions;

TEST(CanopenSdo, FramesMatchTheReferenceVectors) {
  // 605#23001A0120006460: node 5, 0x1A00:01 := 0x60640020.
  const hal::CanFrame map = encodeSdoDownload(5, 0x1A00, 1, 0x60640020, 4);
  EXPECT_EQ(map.id, 0x605U);
  EXPECT_EQ(map.dlc, 8);
  EXPECT_EQ(map.data, (std::array<std::uint8_t, 8>{0x23, 0x00, 0x1A, 0x01, 0x20, 0x00, 0x64, 0x60}));
  // 605#2F00180201000000: 0x1800:02 := 1 (one byte).
  EXPECT_EQ(encodeSdoDownload(5, 0x1800, 2, 1, 1).data,
            (std::array<std::uint8_t, 8>{0x2F, 0x00, 0x18, 0x02, 0x01, 0x00, 0x00, 0x00}));
  // 609 2B 17 10 00 00 00: 0x1017 := 0 (two bytes).
  EXPECT_EQ(encodeSdoDownload(9, 0x1017, 0, 0, 2).data[0], 0x2B);
  // 609 40 77 60 00: upload 0x6077; 589 4B 77 60 00 ...: a two-byte reply.
  const hal::CanFrame up = encodeSdoUpload(9, 0x6077, 0);
  EXPECT_EQ(up.id, 0x609U);
  EXPECT_EQ(up.data[0], 0x40);
  hal::CanFrame reply;
  reply.id = 0x589;
  reply.dlc = 8;
  reply.data = {0x4B, 0x77, 0x60, 0x00, 0x34, 0x12, 0xFF, 0xFF};
  const auto r = decodeSdoResponse(reply);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->kind, SdoResponse::Kind::kUploadData);
  EXPECT_EQ(r->index, 0x6077);
  EXPECT_EQ(r->size, 2);
  EXPECT_EQ(r->value, 0x1234U);
  // 585#60001802...: the download of 0x1800:02 is done.
  reply.id = 0x585;
  reply.data = {0x60, 0x00, 0x18, 0x02, 0, 0, 0, 0};
  EXPECT_EQ(decodeSdoResponse(reply)->kind, SdoResponse::Kind::kDownloadDone);
  // An abort, by name.
  const auto abort = decodeSdoResponse(encodeSdoAbort(5, 0x1A00, 1, 0x06040041));
  ASSERT_TRUE(abort.has_value());
  EXPECT_EQ(abort->abort_code, 0x06040041U);
  EXPECT_EQ(describeSdoAbort(0x06040041), "object cannot be mapped to the PDO");
  EXPECT_EQ(describeSdoAbort(0x08000022), "data cannot be transferred in the present device state");
  // 000 [2] 02 09: stop node 9.
  const hal::CanFrame stop = encodeNmt(NmtCommand::kStop, 9);
  EXPECT_EQ(stop.id, 0U);
  EXPECT_EQ(stop.dlc, 2);
  EXPECT_EQ(stop.data[0], 0x02);
  EXPECT_EQ(stop.data[1], 0x09);
  EXPECT_EQ(describeEmergency(0x4210), "over-temperature");
  EXPECT_EQ(describeEmergency(0x4299), "temperature");
  // A request as the server sees it.
  const auto req = decodeSdoRequest(map);
  ASSERT_TRUE(req.has_value());
  EXPECT_TRUE(req->download);
  EXPECT_EQ(req->value, 0x60640020U);
  hal::CanFrame short_frame = map;
  short_frame.dlc = 4;
  EXPECT_FALSE(decodeSdoRequest(short_frame).has_value());
  EXPECT_FALSE(decodeSdoResponse(short_frame).has_value());
}

struct WheelRig {
  explicit WheelRig(CanopenNodeOptions left = {.node = 1}, CanopenNodeOptions right = {.node = 2}) {
    std::vector<std::unique_ptr<emulators::CanBusDevice>> nodes;
    nodes.push_back(std::make_unique<CanopenNode>(left));
    nodes.push_back(std::make_unique<CanopenNode>(right));
    auto started = CanBusHost::start(std::move(nodes));
    EXPECT_TRUE(started) << (started ? "" : started.error().message);
    if (started) host = std::move(*started);
    // Let the nodes boot (their boot-up messages go out at 10 ms).
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }

  hal::StepResult runFor(Duration d) {
    const auto end = std::chrono::steady_clock::now() + d;
    hal::StepResult r = hal::StepResult::kOk;
    while (std::chrono::steady_clock::now() < end && r == hal::StepResult::kOk) {
      r = wheels.step(stop.get_token());
      hal::WheelEncoderSample s;
      while (stream.ring.tryPop(s)) samples.push_back(s);
    }
    return r;
  }

  /// Runs `f` on node i with the bus paused (the host's thread owns the nodes).
  void withNode(std::size_t i, const std::function<void(CanopenNode&, TimePoint)>& f) {
    host->withNode(i, [&](emulators::CanBusDevice& d, TimePoint now) { f(static_cast<CanopenNode&>(d), now); });
  }

  hal::MonotonicClock clock;
  hal::Doorbell bell;
  hal::SensorStream<hal::WheelEncoderSample> stream{1024, bell};
  hal::DeviceHealth health;
  hal::SensorPublisher<hal::WheelEncoderSample> publisher{hal::DeviceId::fromString("wheels0"), stream, health, clock,
                                                          50.0};
  std::unique_ptr<CanBusHost> host;
  CanopenWheels wheels{[this]() -> Expected<std::unique_ptr<CanChannel>> {
                         const int fd = host->takeDriverFd();
                         if (fd < 0) return fail(Error::unavailable("socketpair: no driver end left"));
                         return std::unique_ptr<CanChannel>(std::make_unique<FdCanChannel>(fd, "socketpair"));
                       },
                       {},
                       publisher};
  std::stop_source stop;
  std::vector<hal::WheelEncoderSample> samples;
};

TEST(CanopenWheels, ConfiguresBothDrivesAndStreamsOnSync) {
  WheelRig rig;
  ASSERT_TRUE(rig.host);
  ASSERT_TRUE(rig.wheels.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_EQ(rig.wheels.state(), CanopenWheels::State::kRunning);
  for (std::size_t i = 0; i < 2; ++i) {
    rig.host->withNode(i, [](emulators::CanBusDevice& d, TimePoint) {
      auto& n = static_cast<CanopenNode&>(d);
      EXPECT_EQ(n.nmtState(), 0x05);
      EXPECT_EQ(n.objectValue(0x1A00, 0), 2U);
      EXPECT_EQ(n.objectValue(0x1A00, 1), 0x60640020U);
      EXPECT_EQ(n.objectValue(0x1A00, 2), 0x606C0020U);
      EXPECT_EQ(n.objectValue(0x1800, 2), 1U);
      EXPECT_EQ(n.objectValue(0x1800, 1) & 0x80000000U, 0U);
      EXPECT_EQ(n.objectValue(0x1017, 0), 100U);
    });
  }
  ASSERT_GT(rig.samples.size(), 35U);  // 50 Hz less the start-up
  // The drives turn at 20000 counts/s; the right one is mounted mirrored.
  // Each sample is stamped when the driver sends SYNC and the emulated
  // drives latch their position when their thread reads it: on a loaded
  // computer that may be a few ms later (CI saw 3.4 ms once). So each
  // interval must be right to within 10 ms (half a SYNC period: a sample
  // stamped a period off still fails), and the typical one within 1.5 ms.
  std::vector<double> errors_ms;
  for (std::size_t i = 1; i < rig.samples.size(); ++i) {
    const auto& a = rig.samples[i - 1];
    const auto& b = rig.samples[i];
    const double dt = toSeconds(b.header.sample_time - a.header.sample_time);
    EXPECT_NEAR(static_cast<double>(b.left_ticks - a.left_ticks), 20'000 * dt, 200) << i;
    EXPECT_NEAR(static_cast<double>(b.right_ticks - a.right_ticks), -20'000 * dt, 200) << i;
    errors_ms.push_back(std::fabs(static_cast<double>(b.left_ticks - a.left_ticks) - 20'000 * dt) / 20.0);
    EXPECT_DOUBLE_EQ(b.left_ticks_per_s, 20'000);
    EXPECT_DOUBLE_EQ(b.right_ticks_per_s, -20'000);
  }
  std::nth_element(errors_ms.begin(), errors_ms.begin() + static_cast<std::ptrdiff_t>(errors_ms.size() / 2),
                   errors_ms.end());
  EXPECT_LT(errors_ms[errors_ms.size() / 2], 1.5) << "median interval error, ms";
  EXPECT_NE(rig.health.deviceInfo().find("nodes 1 (left), 2 (right)"), std::string::npos);
  EXPECT_EQ(rig.wheels.missedTpdos(), 0U);
}

TEST(CanopenWheels, PositionsAreContinuousAcrossTheInt32Wrap) {
  WheelRig rig({.node = 1, .position_start = 2'147'480'000}, {.node = 2, .position_start = -2'147'480'000});
  ASSERT_TRUE(rig.wheels.open());
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  ASSERT_GT(rig.samples.size(), 35U);
  const auto& first = rig.samples.front();
  const auto& last = rig.samples.back();
  const double dt = toSeconds(last.header.sample_time - first.header.sample_time);
  // Within 10 ms of latch delay at either end (see the test above).
  EXPECT_NEAR(static_cast<double>(last.left_ticks - first.left_ticks), 20'000 * dt, 200);
  EXPECT_NEAR(static_cast<double>(last.right_ticks - first.right_ticks), -20'000 * dt, 200);
}

TEST(CanopenWheels, AnAbortedMappingNamesTheObjectAndTheReason) {
  WheelRig rig({.node = 1}, {.node = 2, .refuse_mapping = true});
  ASSERT_TRUE(rig.wheels.open());
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_EQ(rig.health.lastError(),
            "node 2: SDO write of 0x1A00:01 aborted: object cannot be mapped to the PDO (0x06040041)");
}

TEST(CanopenWheels, ARebootedNodeIsReconfiguredAfterTheReopen) {
  WheelRig rig;
  ASSERT_TRUE(rig.wheels.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk) << rig.health.lastError();
  rig.host->withNode(0, [](emulators::CanBusDevice& d, TimePoint now) { d.powerCycle(now); });
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("node 1 rebooted"), std::string::npos) << rig.health.lastError();
  rig.wheels.close();
  ASSERT_TRUE(rig.host->reconnect());
  ASSERT_TRUE(rig.wheels.open());
  const std::size_t before = rig.samples.size();
  ASSERT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_GT(rig.samples.size(), before + 30);
}

TEST(CanopenWheels, ALostHeartbeatFailsTheSession) {
  WheelRig rig;
  ASSERT_TRUE(rig.wheels.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk) << rig.health.lastError();
  rig.withNode(1, [](CanopenNode& n, TimePoint) { n.setSilent(true); });
  EXPECT_EQ(rig.runFor(std::chrono::seconds(1)), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("node 2: heartbeat lost"), std::string::npos) << rig.health.lastError();
  EXPECT_GT(rig.wheels.missedTpdos(), 0U) << "its TPDOs went missing first";
}

TEST(CanopenWheels, WrongTpdoLengthsAndEmergenciesAreCountedAndTheBusOffFails) {
  WheelRig rig({.node = 1}, {.node = 2, .tpdo_length_override = 6});
  ASSERT_TRUE(rig.wheels.open());
  ASSERT_EQ(rig.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk) << rig.health.lastError();
  EXPECT_TRUE(rig.samples.empty());
  EXPECT_GT(rig.health.drops.load(), 10U);
  EXPECT_GT(rig.wheels.missedTpdos(), 10U);

  WheelRig good;
  ASSERT_TRUE(good.wheels.open());
  ASSERT_EQ(good.runFor(std::chrono::milliseconds(500)), hal::StepResult::kOk) << good.health.lastError();
  good.host->withNode(
      0, [](emulators::CanBusDevice& d, TimePoint now) { static_cast<CanopenNode&>(d).sendEmergency(0x4210, now); });
  ASSERT_EQ(good.runFor(std::chrono::milliseconds(200)), hal::StepResult::kOk);
  EXPECT_EQ(good.wheels.emergencies(), 1U);
  EXPECT_EQ(good.health.lastError(), "node 1 EMCY 0x4210: over-temperature");
  good.host->sendErrorFrame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE);
  ASSERT_EQ(good.runFor(std::chrono::milliseconds(100)), hal::StepResult::kOk);
  EXPECT_NE(good.health.lastError().find("error passive"), std::string::npos) << good.health.lastError();
  good.host->sendErrorFrame(CAN_ERR_BUSOFF);
  EXPECT_EQ(good.runFor(std::chrono::milliseconds(200)), hal::StepResult::kFailed);
  EXPECT_NE(good.health.lastError().find("bus-off"), std::string::npos) << good.health.lastError();
}

TEST(CanopenWheels, OpeningSocketCanWithoutAfCanSaysWhy) {
  const auto channel = openSocketCan("usardtest0");
  ASSERT_FALSE(channel);  // no such interface here, with or without AF_CAN
  const std::string& m = channel.error().message;
  EXPECT_TRUE(m.find("no SocketCAN (AF_CAN)") != std::string::npos ||
              m.find("no CAN interface 'usardtest0'") != std::string::npos)
      << m;
}

}  // namespace
}  // namespace usard::drivers::canopen
