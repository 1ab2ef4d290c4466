#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "usard/core/time.hpp"

namespace usard::emulators {

/// A device emulated as a pure model over a byte stream: the host's bytes go
/// in with their arrival time, the device's bytes come out when they are
/// due. Tests drive it in virtual time; EmulatorHost drives it in real time
/// on a pty or a TCP socket.
class ByteDevice {
 public:
  virtual ~ByteDevice() = default;
  /// The host's bytes, arrived at `now`.
  virtual void receive(std::span<const std::uint8_t> bytes, TimePoint now) = 0;
  /// Appends to `out` the bytes due by `now`.
  virtual void transmitDue(TimePoint now, std::vector<std::uint8_t>& out) = 0;
  /// When the next byte is due; TimePoint::max() if nothing is scheduled.
  virtual TimePoint nextDue() const = 0;
  /// Power off and on (unplug and replug) at `now`.
  virtual void powerCycle(TimePoint now) = 0;
  /// The host's connection went away (TCP close or reset).
  virtual void connectionClosed(TimePoint /*now*/) {}
};

}  // namespace usard::emulators
