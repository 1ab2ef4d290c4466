#pragma once

// A CiA 301/402 drive with an incremental encoder, as a pure model on a CAN
// bus (frames in, frames out when due): boot-up and NMT states, a heartbeat
// producer (0x1017), an expedited SDO server over a small object dictionary
// (0x1000, 0x1017, 0x1800, 0x1A00, 0x6064, 0x606C, 0x6077) with the abort
// codes of real drives, TPDO1 on SYNC, EMCY, and the faults: a reboot, a
// silent node, refused mappings, a wrong TPDO length.
//
// CanBusHost serves a set of such nodes on one end of an AF_UNIX
// SOCK_SEQPACKET socket pair carrying struct can_frame, the other end going
// to the driver's FdCanChannel: the same code path as SocketCAN.

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/core/time.hpp"
#include "usard/hal/can_frame.hpp"
#include "usard/hal/clock.hpp"

namespace usard::emulators {

class CanBusDevice {
 public:
  virtual ~CanBusDevice() = default;
  virtual void receive(const hal::CanFrame& frame, TimePoint now) = 0;
  virtual void transmitDue(TimePoint now, std::vector<hal::CanFrame>& out) = 0;
  virtual TimePoint nextDue() const = 0;
  virtual void powerCycle(TimePoint now) = 0;
};

struct CanopenNodeOptions {
  std::uint8_t node{1};
  std::int32_t position_start{0};          ///< counts; near 2^31 to test the wrap
  std::int32_t velocity_counts_s{20'000};  ///< constant wheel speed
  bool refuse_mapping{false};              ///< abort 0x06040041 on mapping 0x6064
  std::uint8_t tpdo_length_override{0};    ///< nonzero: TPDO1 sent with this DLC (a length error)
  Duration tpdo_delay{std::chrono::microseconds(300)};
};

class CanopenNode final : public CanBusDevice {
 public:
  explicit CanopenNode(CanopenNodeOptions options);

  void receive(const hal::CanFrame& frame, TimePoint now) override;
  void transmitDue(TimePoint now, std::vector<hal::CanFrame>& out) override;
  TimePoint nextDue() const override;
  void powerCycle(TimePoint now) override;

  void setSilent(bool silent) { silent_ = silent; }
  void sendEmergency(std::uint16_t code, TimePoint now);

  // ---- truth, for tests -----------------------------------------------------
  std::uint8_t nmtState() const { return state_; }
  std::int32_t positionAt(TimePoint t) const;
  std::uint32_t objectValue(std::uint16_t index, std::uint8_t sub) const;
  int sdoRequests() const { return sdo_requests_; }

 private:
  void queue(TimePoint due, const hal::CanFrame& f);
  void handleSdo(const hal::CanFrame& frame, TimePoint now);
  void resetObjects();

  CanopenNodeOptions options_;
  TimePoint power_on_{};
  std::uint8_t state_{0x7F};
  bool silent_{false};
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> od_;
  TimePoint next_heartbeat_{TimePoint::max()};
  int sync_count_{0};
  int sdo_requests_{0};
  std::deque<std::pair<TimePoint, hal::CanFrame>> out_;
};

/// Serves CAN nodes behind a socket pair; the driver gets the other end.
class CanBusHost {
 public:
  static Expected<std::unique_ptr<CanBusHost>> start(std::vector<std::unique_ptr<CanBusDevice>> nodes);
  ~CanBusHost();
  CanBusHost(const CanBusHost&) = delete;
  CanBusHost& operator=(const CanBusHost&) = delete;

  /// The driver's end: hand it to an FdCanChannel (once per connection).
  int takeDriverFd();
  /// A fresh socket pair for the driver (after it closed the last end).
  Status reconnect();
  /// Sends an error frame (CAN_ERR_FLAG | `error_class`, as the kernel does).
  void sendErrorFrame(std::uint32_t error_class, std::uint8_t controller_detail = 0);
  void withNode(std::size_t i, const std::function<void(CanBusDevice&, TimePoint)>& f);
  std::uint64_t framesFromDriver() const;

 private:
  explicit CanBusHost(std::vector<std::unique_ptr<CanBusDevice>> nodes);
  void pump(const std::stop_token& stop);

  std::vector<std::unique_ptr<CanBusDevice>> nodes_;
  hal::MonotonicClock clock_;
  mutable std::mutex mutex_;
  int bus_fd_{-1};
  int driver_fd_{-1};
  std::uint64_t from_driver_{0};
  std::jthread thread_;
};

}  // namespace usard::emulators
