#include "usard/hal/device_health.hpp"

#include <algorithm>
#include <cstring>

namespace usard::hal {

std::string_view toString(DeviceState s) noexcept {
  switch (s) {
    case DeviceState::kStopped: return "stopped";
    case DeviceState::kOpening: return "opening";
    case DeviceState::kStreaming: return "streaming";
    case DeviceState::kStalled: return "stalled";
    case DeviceState::kError: return "error";
    case DeviceState::kFinished: return "finished";
  }
  return "unknown";
}

std::string_view toString(ClockSource s) noexcept {
  switch (s) {
    case ClockSource::kNone: return "none";
    case ClockSource::kStream: return "stream";
    case ClockSource::kRoundTrips: return "round-trips";
  }
  return "unknown";
}

void DeviceHealth::setDeviceInfo(std::string_view info) noexcept {
  std::lock_guard lock(error_mutex_);
  const std::size_t n = std::min(info.size(), device_info_.size() - 1);
  std::memcpy(device_info_.data(), info.data(), n);
  device_info_[n] = '\0';
}

std::string DeviceHealth::deviceInfo() const {
  std::lock_guard lock(error_mutex_);
  return std::string(device_info_.data());
}

void DeviceHealth::noteError(std::string_view message) noexcept {
  errors.fetch_add(1, std::memory_order_relaxed);
  std::unique_lock lock(error_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  const std::size_t n = std::min(message.size(), last_error_.size() - 1);
  std::memcpy(last_error_.data(), message.data(), n);
  last_error_[n] = '\0';
}

std::string DeviceHealth::lastError() const {
  std::lock_guard lock(error_mutex_);
  return std::string(last_error_.data());
}

}  // namespace usard::hal
