#pragma once

// A UVC webcam as a hal::VisualCamera: a session over a FrameSource (OpenCV's
// VideoCapture with CAP_V4L2, opened by its /dev/v4l/by-id path, MJPG, a
// small kernel buffer), publishing RGB frames through the visual camera's
// HAL path. The kernel buffer timestamp (CLOCK_MONOTONIC, the daemon's
// clock on the robot) is the sample time when it is plausible.
//
// Stale frames (after an unplug, read() may go on returning the last frame
// or an empty one while isOpened() stays true): a repeated buffer
// timestamp is counted; `stale_limit` in a row, or no frame for `watchdog`,
// fails the session and the runner re-opens it with backoff.

#include <functional>
#include <memory>
#include <string>

#include "usard/drivers/frame_source.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::drivers::v4l2 {

using FrameSourceFactory = std::function<Expected<std::unique_ptr<FrameSource>>()>;

struct V4l2CameraOptions {
  double rate_hz{15};
  int width{640};
  int height{480};
  Duration watchdog{std::chrono::seconds(1)};
  int stale_limit{5};
  /// A kernel stamp further than this from the arrival is not trusted.
  Duration max_stamp_age{std::chrono::milliseconds(500)};
};

class V4l2Camera final : public hal::VisualCamera {
 public:
  V4l2Camera(FrameSourceFactory make_source, V4l2CameraOptions options, Publisher& publisher);
  ~V4l2Camera() override;

  std::string_view backendName() const noexcept override { return "v4l2"; }
  Status open() override;
  hal::StepResult step(const std::stop_token& stop) noexcept override;
  void close() noexcept override;

  struct Counters {
    std::uint64_t frames{0};
    std::uint64_t stale{0};
    std::uint64_t wrong_size{0};
    std::uint64_t host_stamped{0};  ///< frames whose kernel stamp was missing or implausible
    std::uint64_t stalls{0};
  };
  const Counters& counters() const noexcept { return counters_; }

 private:
  FrameSourceFactory make_source_;
  V4l2CameraOptions options_;
  Publisher& publisher_;
  std::unique_ptr<FrameSource> source_;
  CapturedFrame frame_;
  Counters counters_;
  std::int64_t last_stamp_ns_{-1};
  int stale_in_a_row_{0};
  std::uint64_t reported_lost_{0};
  TimePoint last_frame_{};
};

}  // namespace usard::drivers::v4l2
