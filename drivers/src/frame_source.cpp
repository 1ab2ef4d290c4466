#include "usard/drivers/frame_source.hpp"

#include <cstring>

namespace usard::drivers {

FrameMailbox::FrameMailbox(std::size_t max_frame_bytes) : max_bytes_(max_frame_bytes) {
  slot_.bytes.reserve(max_frame_bytes);
}

void FrameMailbox::put(const std::uint8_t* data, std::size_t bytes, int width, int height, int bytes_per_pixel,
                       TimePoint arrival, std::int64_t device_time_ns, std::uint64_t sequence) noexcept {
  {
    std::lock_guard lock(mutex_);
    if (bytes > max_bytes_) {
      ++oversized_;
      return;
    }
    if (full_) ++replaced_;
    slot_.bytes.resize(bytes);  // within the reserved capacity: no allocation
    if (bytes > 0) std::memcpy(slot_.bytes.data(), data, bytes);
    slot_.width = width;
    slot_.height = height;
    slot_.bytes_per_pixel = bytes_per_pixel;
    slot_.arrival = arrival;
    slot_.device_time_ns = device_time_ns;
    slot_.sequence = sequence;
    full_ = true;
  }
  ready_.notify_one();
}

void FrameMailbox::fail(std::string message) {
  {
    std::lock_guard lock(mutex_);
    failure_ = std::move(message);
  }
  ready_.notify_one();
}

Expected<bool> FrameMailbox::take(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept {
  std::unique_lock lock(mutex_);
  if (!full_ && failure_.empty()) ready_.wait_for(lock, timeout, [this] { return full_ || !failure_.empty(); });
  if (full_) {
    const std::size_t n = std::min(slot_.bytes.size(), out.bytes.capacity());
    out.bytes.resize(n);
    if (n > 0) std::memcpy(out.bytes.data(), slot_.bytes.data(), n);
    out.width = slot_.width;
    out.height = slot_.height;
    out.bytes_per_pixel = slot_.bytes_per_pixel;
    out.arrival = slot_.arrival;
    out.device_time_ns = slot_.device_time_ns;
    out.sequence = slot_.sequence;
    full_ = false;
    return true;
  }
  if (!failure_.empty()) return tl::unexpected(Error::unavailable(failure_));
  return false;
}

void FrameMailbox::reset() noexcept {
  std::lock_guard lock(mutex_);
  full_ = false;
  failure_.clear();
}

std::uint64_t FrameMailbox::replaced() const noexcept {
  std::lock_guard lock(mutex_);
  return replaced_;
}

std::uint64_t FrameMailbox::oversized() const noexcept {
  std::lock_guard lock(mutex_);
  return oversized_;
}

}  // namespace usard::drivers
