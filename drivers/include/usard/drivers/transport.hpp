#pragma once

// Byte transports the serial-line and socket drivers talk through: a serial
// tty (USB-ACM or RS-232) and a TCP connection. A read waits at most its
// timeout; a write never waits longer than its bound. A device that went
// away reads as Error::kUnavailable, so the driver can tell "unplugged" from
// "quiet".

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "usard/core/error.hpp"
#include "usard/core/time.hpp"

namespace usard::drivers {

class ByteTransport {
 public:
  virtual ~ByteTransport() = default;
  ByteTransport() = default;
  ByteTransport(const ByteTransport&) = delete;
  ByteTransport& operator=(const ByteTransport&) = delete;

  /// Waits up to `timeout` for bytes and reads what is there: 0 on timeout.
  [[nodiscard]] virtual Expected<std::size_t> read(std::span<std::uint8_t> buffer, Duration timeout) noexcept = 0;
  /// Writes all of `bytes`, waiting at most about 100 ms for room.
  [[nodiscard]] virtual Status write(std::span<const std::uint8_t> bytes) noexcept = 0;
  /// Discards bytes received but not read yet.
  virtual void flushInput() noexcept {}
  virtual void close() noexcept = 0;
  /// What it is connected to, for messages: "/dev/ttyACM0", "192.168.0.10:10940".
  virtual const std::string& describe() const noexcept = 0;
};

/// An open file descriptor (tty, socket, pty) as a transport. Owns the fd.
class FdTransport final : public ByteTransport {
 public:
  FdTransport(int fd, std::string description) noexcept;
  ~FdTransport() override;

  Expected<std::size_t> read(std::span<std::uint8_t> buffer, Duration timeout) noexcept override;
  Status write(std::span<const std::uint8_t> bytes) noexcept override;
  void flushInput() noexcept override;
  void close() noexcept override;
  const std::string& describe() const noexcept override { return description_; }
  int fd() const noexcept { return fd_; }

 private:
  int fd_;
  std::string description_;
};

/// How a device opens its transport, again after each failure.
using TransportFactory = std::function<Expected<std::unique_ptr<ByteTransport>>()>;

/// Opens a serial port raw (8N1, no flow control, non-blocking), takes it
/// exclusively (TIOCEXCL and an flock that root cannot bypass either), and
/// flushes it. The errors say what to do: a missing device, missing
/// permission, a port another process holds.
Expected<std::unique_ptr<FdTransport>> openSerialPort(const std::string& path, int baud = 115200);

/// Connects to "host:port" within `timeout`, with TCP_NODELAY and keepalive
/// probes that notice a half-open connection within a few seconds.
Expected<std::unique_ptr<FdTransport>> connectTcp(const std::string& host_port, Duration timeout);

}  // namespace usard::drivers
