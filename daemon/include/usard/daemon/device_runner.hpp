#pragma once

#include <chrono>
#include <memory>
#include <stop_token>
#include <string>

#include "usard/hal/device_health.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::daemon {

/// Retry policy after a device fails to open or fails while streaming.
struct Backoff {
  std::chrono::milliseconds initial{250};
  std::chrono::milliseconds max{5000};
};

/// Drives one device on its own thread: open, step until finished or
/// stopped, and after a failure close and re-open with exponential backoff.
/// A device that keeps failing never takes the daemon down; it shows as
/// "error" with its last message in the status.
class DeviceRunner {
 public:
  DeviceRunner(std::string name, std::unique_ptr<hal::Device> device, hal::DeviceHealth& health, Backoff backoff = {});

  void run(const std::stop_token& stop) noexcept;
  /// Any thread: the first open attempt has been made (successful or not).
  bool firstOpenAttempted() const noexcept { return first_open_done_.load(std::memory_order_acquire); }
  /// Any thread: the first open attempt failed (the device is missing).
  bool firstOpenFailed() const noexcept { return first_open_failed_.load(std::memory_order_acquire); }
  const std::string& name() const noexcept { return name_; }
  std::string_view backendName() const noexcept { return device_->backendName(); }

 private:
  std::string name_;
  std::unique_ptr<hal::Device> device_;
  hal::DeviceHealth& health_;
  Backoff backoff_;
  std::atomic<bool> first_open_done_{false};
  std::atomic<bool> first_open_failed_{false};
};

}  // namespace usard::daemon
