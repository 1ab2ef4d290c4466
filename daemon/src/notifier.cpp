#include "usard/daemon/notifier.hpp"

#include <systemd/sd-daemon.h>

namespace usard::daemon {

void Notifier::ready() const {
  sd_notify(0, "READY=1");
}
void Notifier::stopping() const {
  sd_notify(0, "STOPPING=1");
}
void Notifier::watchdog() const {
  sd_notify(0, "WATCHDOG=1");
}

void Notifier::status(const std::string& line) const {
  std::string one_line = line;
  for (char& c : one_line) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  sd_notify(0, ("STATUS=" + one_line).c_str());
}

std::optional<std::chrono::microseconds> Notifier::watchdogInterval() const {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0) return std::chrono::microseconds(usec);
  return std::nullopt;
}

}  // namespace usard::daemon
