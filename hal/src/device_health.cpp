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
