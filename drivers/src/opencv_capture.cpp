#include "usard/drivers/opencv_capture.hpp"

#include <pthread.h>

#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace usard::drivers {

struct OpenCvCaptureSource::Capture {
  cv::VideoCapture capture;
  cv::Mat frame;
  cv::Mat converted;
};

OpenCvCaptureSource::OpenCvCaptureSource(std::string path, CaptureSettings settings, const hal::Clock& clock)
    : MailboxFrameSource([&] {
        std::size_t most = 0;
        for (const auto& [w, h] : settings.sizes) {
          most = std::max(most, static_cast<std::size_t>(w * h * settings.bytes_per_pixel));
        }
        return most;
      }()),
      path_(std::move(path)),
      settings_(std::move(settings)),
      clock_(clock) {}

OpenCvCaptureSource::~OpenCvCaptureSource() {
  stop();
}

Status OpenCvCaptureSource::start() {
  stop();
  mailbox_.reset();
  std::error_code ec;
  if (settings_.api_preference == cv::CAP_V4L2 && !std::filesystem::exists(path_, ec)) {
    return fail(Error::unavailable(path_ + " does not exist (unplugged? check /dev/v4l/by-id)"));
  }
  auto c = std::make_unique<Capture>();
  try {
    if (!c->capture.open(path_, settings_.api_preference)) {
      return fail(Error::unavailable("cannot open camera " + path_ + " (busy, or not a capture device?)"));
    }
    if (!settings_.fourcc.empty() && settings_.fourcc.size() == 4) {
      const auto& f = settings_.fourcc;
      c->capture.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc(f[0], f[1], f[2], f[3]));
    }
    if (!settings_.convert_rgb) c->capture.set(cv::CAP_PROP_CONVERT_RGB, 0);
    if (settings_.buffer_size > 0) c->capture.set(cv::CAP_PROP_BUFFERSIZE, settings_.buffer_size);
    for (const auto& [w, h] : settings_.sizes) {
      c->capture.set(cv::CAP_PROP_FRAME_WIDTH, w);
      c->capture.set(cv::CAP_PROP_FRAME_HEIGHT, h);
      if (std::lround(c->capture.get(cv::CAP_PROP_FRAME_WIDTH)) == w &&
          std::lround(c->capture.get(cv::CAP_PROP_FRAME_HEIGHT)) == h) {
        break;
      }
    }
    if (settings_.fps > 0) c->capture.set(cv::CAP_PROP_FPS, settings_.fps);
    description_ = fmt::format("{} via OpenCV {} ({}): {}x{}", path_, CV_VERSION, c->capture.getBackendName(),
                               std::lround(c->capture.get(cv::CAP_PROP_FRAME_WIDTH)),
                               std::lround(c->capture.get(cv::CAP_PROP_FRAME_HEIGHT)));
  } catch (const cv::Exception& e) {
    return fail(Error::unavailable("camera " + path_ + ": " + e.what()));
  }
  capture_ = std::move(c);
  thread_ = std::jthread([this](const std::stop_token& st) {
    (void)pthread_setname_np(pthread_self(), "usard-v4l2cap");
    run(st);
  });
  return {};
}

void OpenCvCaptureSource::stop() noexcept {
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
  if (capture_) {
    try {
      capture_->capture.release();
    } catch (...) {  // NOLINT(bugprone-empty-catch): releasing a device that is gone
    }
    capture_.reset();
  }
}

void OpenCvCaptureSource::run(const std::stop_token& stop) noexcept {
  // The transport's own thread: OpenCV may allocate and throw here; the
  // device thread only ever sees the mailbox.
  int failed = 0;
  std::uint64_t sequence = 0;
  try {
    while (!stop.stop_requested()) {
      Capture& c = *capture_;
      if (!c.capture.read(c.frame) || c.frame.empty()) {
        if (++failed >= settings_.failed_reads_limit) {
          mailbox_.fail(fmt::format("{}: {} reads in a row gave no frame (unplugged?)", path_, failed));
          return;
        }
        continue;
      }
      failed = 0;
      const TimePoint arrival = clock_.now();
      // V4L2: the buffer's kernel timestamp (CLOCK_MONOTONIC) in ms.
      const double pos_ms = c.capture.get(cv::CAP_PROP_POS_MSEC);
      const std::int64_t device_ns = pos_ms > 0 ? std::llround(pos_ms * 1e6) : -1;
      const cv::Mat* out = &c.frame;
      if (settings_.bytes_per_pixel == 3) {
        if (c.frame.type() != CV_8UC3) {
          mailbox_.fail(fmt::format("{}: frames of OpenCV type {}, not 8-bit colour", path_, c.frame.type()));
          return;
        }
        cv::cvtColor(c.frame, c.converted, cv::COLOR_BGR2RGB);
        out = &c.converted;
      } else if (c.frame.elemSize() != static_cast<std::size_t>(settings_.bytes_per_pixel)) {
        mailbox_.fail(fmt::format("{}: {}-byte pixels, not {} (did OpenCV convert Y16 to 8 bits?)", path_,
                                  c.frame.elemSize(), settings_.bytes_per_pixel));
        return;
      }
      const cv::Mat packed = out->isContinuous() ? *out : out->clone();
      mailbox_.put(packed.data, packed.total() * packed.elemSize(), packed.cols, packed.rows, settings_.bytes_per_pixel,
                   arrival, device_ns, sequence++);
    }
  } catch (const std::exception& e) {
    mailbox_.fail(path_ + ": " + e.what());
  }
}

}  // namespace usard::drivers
