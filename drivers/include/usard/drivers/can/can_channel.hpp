#pragma once

// CAN frames in and out of a file descriptor that carries struct can_frame
// records: a SocketCAN CAN_RAW socket on the robot, one end of an AF_UNIX
// SOCK_SEQPACKET socket pair in the tests. Both go through the same read and
// write code, so the tests exercise what runs on the robot.

#include <cstdint>
#include <memory>
#include <string>

#include "usard/core/error.hpp"
#include "usard/core/time.hpp"
#include "usard/hal/can_frame.hpp"

namespace usard::drivers {

/// What a read brought.
struct CanEvent {
  enum class Kind : std::uint8_t {
    kNone,          ///< nothing within the timeout
    kFrame,         ///< a data frame (or an RTR, flagged)
    kBusOff,        ///< the controller went bus-off
    kErrorPassive,  ///< the controller's error counters passed 127
    kBusError,      ///< another error frame (protocol violation, lost arbitration, ...)
    kRestarted,     ///< the controller restarted after bus-off
  } kind{Kind::kNone};
  hal::CanFrame frame{};
  bool rtr{false};
};

class CanChannel {
 public:
  virtual ~CanChannel() = default;
  CanChannel() = default;
  CanChannel(const CanChannel&) = delete;
  CanChannel& operator=(const CanChannel&) = delete;

  /// Waits up to `timeout` for one frame or error.
  [[nodiscard]] virtual Expected<CanEvent> read(Duration timeout) noexcept = 0;
  /// Queues one frame. A full transmit queue (ENOBUFS) is Error::kUnavailable
  /// with "transmit queue full": the caller counts it and carries on.
  [[nodiscard]] virtual Status write(const hal::CanFrame& frame) noexcept = 0;
  virtual const std::string& describe() const noexcept = 0;
};

/// A channel over an fd carrying struct can_frame. Owns the fd.
class FdCanChannel final : public CanChannel {
 public:
  FdCanChannel(int fd, std::string description) noexcept;
  ~FdCanChannel() override;
  Expected<CanEvent> read(Duration timeout) noexcept override;
  Status write(const hal::CanFrame& frame) noexcept override;
  const std::string& describe() const noexcept override { return description_; }

 private:
  int fd_;
  std::string description_;
};

/// Opens `interface` ("can0") as a CAN_RAW socket with error frames on.
/// Where the kernel has no AF_CAN the error says so (and how to get it).
Expected<std::unique_ptr<FdCanChannel>> openSocketCan(const std::string& interface);

}  // namespace usard::drivers
