#pragma once

// Runs a ByteDevice in real time behind a pseudo-terminal (a USB-ACM or
// RS-232 device) or a loopback TCP listener (an Ethernet device), on its own
// thread, with the faults of real links: unplug and replug (the pty's master
// closes and a new one appears behind the same by-id style symlink), a TCP
// reset, and delivery in bursts.

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "usard/core/error.hpp"
#include "usard/emulators/byte_device.hpp"
#include "usard/hal/clock.hpp"

namespace usard::emulators {

class EmulatorHost {
 public:
  enum class Link { kPty, kTcp };

  /// Starts serving `device`. For kPty, `link_path` is the symlink to the
  /// pty's slave that the driver opens (as /dev/serial/by-id/...); for kTcp
  /// it is the port to listen on (empty: any free one), and the endpoint is
  /// "127.0.0.1:<port>".
  static Expected<std::unique_ptr<EmulatorHost>> start(Link link, std::unique_ptr<ByteDevice> device,
                                                       const std::string& link_path = {});
  ~EmulatorHost();
  EmulatorHost(const EmulatorHost&) = delete;
  EmulatorHost& operator=(const EmulatorHost&) = delete;

  /// What the driver opens: the symlink path or "127.0.0.1:port".
  const std::string& endpoint() const { return endpoint_; }

  /// Runs `f` on the device with the pump paused (fault injection, truth).
  void withDevice(const std::function<void(ByteDevice&, TimePoint now)>& f);

  /// Pty: closes the master (the driver's reads see a hang-up) and removes
  /// the symlink. TCP: resets the connection and stops accepting.
  void unplug();
  /// Pty: a new pty behind the same symlink, the device power-cycled.
  /// TCP: accepts again, the device power-cycled.
  Status replug();
  /// TCP: sends a reset to the connected client (the device stays powered).
  void resetConnection();
  /// Delivers the device's bytes in bursts no more often than `period`
  /// (a USB-serial adapter's latency timer); zero: as soon as due.
  void setBurstPeriod(Duration period);

  std::uint64_t connections() const;

 private:
  EmulatorHost(Link link, std::unique_ptr<ByteDevice> device, std::string link_path);
  Status openLink();
  void closeLink();
  void pump(const std::stop_token& stop);

  Link link_;
  std::unique_ptr<ByteDevice> device_;
  std::string link_path_;
  std::string endpoint_;
  hal::MonotonicClock clock_;
  mutable std::mutex mutex_;
  int master_fd_{-1};  // pty master
  int slave_fd_{-1};   // held open so the master never reads EIO between driver opens
  int listen_fd_{-1};  // tcp
  int client_fd_{-1};  // tcp
  bool plugged_{true};
  Duration burst_period_{0};
  TimePoint last_burst_{};
  std::uint64_t connections_{0};
  std::jthread thread_;
};

}  // namespace usard::emulators
