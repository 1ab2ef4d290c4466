#pragma once

#include <chrono>
#include <optional>
#include <string>

namespace usard::daemon {

/// The systemd notification protocol (sd_notify(3)). Without $NOTIFY_SOCKET
/// (not run by systemd) every call does nothing.
class Notifier {
 public:
  void ready() const;
  void stopping() const;
  void status(const std::string& line) const;
  void watchdog() const;
  /// The interval systemd expects watchdog pings in, if it asked for them.
  std::optional<std::chrono::microseconds> watchdogInterval() const;
};

}  // namespace usard::daemon
