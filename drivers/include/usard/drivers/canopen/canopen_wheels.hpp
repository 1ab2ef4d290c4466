#pragma once

// Two CANopen drives (left and right wheel) as hal::WheelEncoders.
//
// Start-up per node, as ros_canopen orders it: NMT pre-operational; TPDO1
// disabled (0x1800:01 bit 31), its mapping cleared, position actual (0x6064)
// and velocity actual (0x606C) mapped, transmission on every SYNC, TPDO1
// enabled; heartbeat producer (0x1017); NMT start. An SDO abort fails the
// session with the abort's name. Then the session sends SYNC at the
// configured rate, and a sample is published when both nodes' TPDOs for a
// SYNC are in, stamped with the SYNC's time (every node sampled on it). A
// TPDO missing from its SYNC window is a lost sample; a node's boot-up or a
// heartbeat missing for 3 periods fails the session, so that the runner
// re-opens and reconfigures; bus-off fails it too. EMCY messages are noted
// by name.

#include <array>
#include <functional>
#include <memory>
#include <string>

#include "usard/drivers/can/can_channel.hpp"
#include "usard/drivers/canopen/codec.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::drivers::canopen {

struct CanopenWheelOptions {
  std::uint8_t left_node{1};
  std::uint8_t right_node{2};
  double sync_rate_hz{50};
  std::uint16_t heartbeat_ms{100};
  Duration sdo_timeout{std::chrono::milliseconds(200)};
  /// +1 or -1 per wheel: a drive mounted mirrored counts backwards.
  int left_sign{1};
  int right_sign{-1};
};

using CanChannelFactory = std::function<Expected<std::unique_ptr<CanChannel>>()>;

class CanopenWheels final : public hal::WheelEncoders {
 public:
  enum class State : std::uint8_t { kConfiguring, kRunning, kFailed };

  CanopenWheels(CanChannelFactory open_channel, CanopenWheelOptions options, Publisher& publisher);

  std::string_view backendName() const noexcept override { return "canopen"; }
  Status open() override;
  hal::StepResult step(const std::stop_token& stop) noexcept override;
  void close() noexcept override;

  State state() const noexcept { return state_; }
  std::uint64_t missedTpdos() const noexcept { return missed_tpdos_; }
  std::uint64_t emergencies() const noexcept { return emergencies_; }
  std::uint64_t transmitQueueFull() const noexcept { return tx_full_; }

 private:
  struct Write {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t value;
    int size;
  };
  struct Node {
    std::uint8_t id{0};
    TimePoint last_heartbeat{};
    bool tpdo_in{false};
    std::int32_t position{0};
    std::int32_t velocity{0};
    PositionUnwrapper unwrap;
  };

  Status sendFrame(const hal::CanFrame& f);
  Status nextConfigStep(TimePoint now);
  Status handle(const CanEvent& event, TimePoint now, const std::stop_token& stop);
  void sync(TimePoint now, const std::stop_token& stop);
  std::vector<Write> configuration(std::uint8_t node) const;

  CanChannelFactory open_channel_;
  CanopenWheelOptions options_;
  Publisher& publisher_;
  std::unique_ptr<CanChannel> channel_;
  State state_{State::kConfiguring};
  std::array<Node, 2> nodes_;
  // Configuration progress: which node, which write; -1 = NMT pre-op first.
  std::size_t config_node_{0};
  int config_step_{-1};
  TimePoint sdo_sent_{};
  int sdo_resends_{0};
  TimePoint next_sync_{};
  TimePoint last_sync_{};
  bool sync_outstanding_{false};
  std::uint64_t missed_tpdos_{0};
  std::uint64_t reported_missed_{0};
  std::uint64_t emergencies_{0};
  std::uint64_t tx_full_{0};
};

}  // namespace usard::drivers::canopen
