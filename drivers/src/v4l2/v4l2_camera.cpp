#include "usard/drivers/v4l2/v4l2_camera.hpp"

#include <algorithm>
#include <cstring>

namespace usard::drivers::v4l2 {

V4l2Camera::V4l2Camera(FrameSourceFactory make_source, V4l2CameraOptions options, Publisher& publisher)
    : make_source_(std::move(make_source)), options_(options), publisher_(publisher) {
  frame_.bytes.reserve(static_cast<std::size_t>(options.width) * static_cast<std::size_t>(options.height) * 3);
}

V4l2Camera::~V4l2Camera() {
  close();
}

Status V4l2Camera::open() {
  close();
  publisher_.core().setState(hal::DeviceState::kOpening);
  auto made = make_source_();
  if (!made) return fail(made.error());
  source_ = std::move(*made);
  if (auto started = source_->start(); !started) {
    source_.reset();
    return fail(started.error());
  }
  publisher_.core().health().setDeviceInfo(source_->describe());
  last_stamp_ns_ = -1;
  stale_in_a_row_ = 0;
  reported_lost_ = source_->framesLost();
  last_frame_ = publisher_.core().clock().now();
  return {};
}

void V4l2Camera::close() noexcept {
  if (source_) {
    source_->stop();
    source_.reset();
  }
}

hal::StepResult V4l2Camera::step(const std::stop_token& stop) noexcept {
  if (!source_) return hal::StepResult::kFailed;
  const Duration period = durationFromSeconds(1.0 / std::max(0.1, options_.rate_hz));
  auto got = source_->next(frame_, period);
  const TimePoint now = publisher_.core().clock().now();
  if (!got) {
    publisher_.core().noteError("camera lost: " + got.error().message);
    return hal::StepResult::kFailed;
  }
  if (const std::uint64_t lost = source_->framesLost(); lost > reported_lost_) {
    publisher_.core().countDeviceDrops(lost - reported_lost_);  // replaced before we took them
    reported_lost_ = lost;
  }
  if (!*got) {
    if (now - last_frame_ > options_.watchdog) {
      ++counters_.stalls;
      publisher_.core().noteError("no camera frame for " + std::to_string(toSeconds(now - last_frame_)) +
                                  " s: re-opening");
      return hal::StepResult::kFailed;
    }
    return hal::StepResult::kOk;
  }
  last_frame_ = now;
  if (frame_.width != options_.width || frame_.height != options_.height || frame_.bytes_per_pixel != 3 ||
      frame_.bytes.size() != static_cast<std::size_t>(options_.width * options_.height * 3)) {
    ++counters_.wrong_size;
    publisher_.core().noteError("the camera gives " + std::to_string(frame_.width) + "x" +
                                std::to_string(frame_.height) + "; devices.visual_camera says " +
                                std::to_string(options_.width) + "x" + std::to_string(options_.height));
    publisher_.core().countDeviceDrops(1);
    return counters_.wrong_size % 30 == 0 ? hal::StepResult::kFailed : hal::StepResult::kOk;
  }
  if (frame_.device_time_ns >= 0 && frame_.device_time_ns == last_stamp_ns_) {
    ++counters_.stale;
    if (++stale_in_a_row_ >= options_.stale_limit) {
      publisher_.core().noteError("the camera repeats its last frame (stale): re-opening");
      return hal::StepResult::kFailed;
    }
    return hal::StepResult::kOk;
  }
  stale_in_a_row_ = 0;
  last_stamp_ns_ = frame_.device_time_ns;
  TimePoint sample_time = frame_.arrival;
  const TimePoint stamp = timeFromNanos(frame_.device_time_ns);
  if (frame_.device_time_ns > 0 && stamp <= frame_.arrival && frame_.arrival - stamp <= options_.max_stamp_age) {
    sample_time = stamp;  // uvcvideo stamps near the start of the frame, on CLOCK_MONOTONIC
  } else {
    ++counters_.host_stamped;
  }
  std::byte* pixels = publisher_.beginFrame();
  if (pixels == nullptr) {
    publisher_.core().countOverflow();
    return hal::StepResult::kOk;
  }
  std::memcpy(pixels, frame_.bytes.data(), frame_.bytes.size());
  publisher_.draft().exposure_s = 0.0F;
  const std::int64_t device_ns = frame_.device_time_ns >= 0 ? frame_.device_time_ns : toNanos(frame_.arrival);
  if (publisher_.publish(sample_time, device_ns, stop)) {
    ++counters_.frames;
    publisher_.advanceWatermark(sample_time);
  }
  return hal::StepResult::kOk;
}

}  // namespace usard::drivers::v4l2
