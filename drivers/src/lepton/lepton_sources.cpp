#include "usard/drivers/lepton/lepton_sources.hpp"

#include <libusb.h>
#include <libuvc/libuvc.h>

#include <fmt/format.h>

#include "usard/drivers/opencv_capture.hpp"

namespace usard::drivers::lepton {
namespace {

constexpr int kFps = 9;

std::string uvcError(int code) {
  return fmt::format("{} ({})", uvc_strerror(static_cast<uvc_error_t>(code)), code);
}

class LibuvcSource final : public LeptonSource {
 public:
  LibuvcSource(std::string serial, const hal::Clock& clock)
      : serial_(std::move(serial)), clock_(clock), mailbox_(kMaxFrameBytes) {}
  ~LibuvcSource() override { stop(); }
  LibuvcSource(const LibuvcSource&) = delete;
  LibuvcSource& operator=(const LibuvcSource&) = delete;

  Status start() override {
    stop();
    mailbox_.reset();
    if (const int rc = uvc_init(&context_, nullptr); rc < 0) return fail(Error::io("uvc_init: " + uvcError(rc)));
    const char* serial = serial_.empty() ? nullptr : serial_.c_str();
    if (const int rc = uvc_find_device(context_, &device_, kVendorId, kProductId, serial); rc < 0) {
      stop();
      return fail(
          Error::unavailable(fmt::format("no PureThermal board (USB {:04x}:{:04x}{}) found: {} (unplugged?)", kVendorId,
                                         kProductId, serial_.empty() ? "" : " serial " + serial_, uvcError(rc))));
    }
    if (const int rc = uvc_open(device_, &handle_); rc < 0) {
      const std::string hint = rc == UVC_ERROR_ACCESS ? ": the udev rule must give the usard user the device"
                               : rc == UVC_ERROR_BUSY ? ": another program holds it, or uvcvideo cannot be detached"
                                                      : "";
      stop();
      return fail(Error::unavailable("cannot open the PureThermal board: " + uvcError(rc) + hint));
    }
    uvc_stream_ctrl_t control{};
    // Telemetry rows make the frame counter and the uptime available.
    int rc = uvc_get_stream_ctrl_format_size(handle_, &control, UVC_FRAME_FORMAT_GRAY16, kWidth,
                                             kImageRows + kTelemetryRows, kFps);
    rows_ = kImageRows + kTelemetryRows;
    if (rc < 0) {
      rc = uvc_get_stream_ctrl_format_size(handle_, &control, UVC_FRAME_FORMAT_GRAY16, kWidth, kImageRows, kFps);
      rows_ = kImageRows;
    }
    if (rc < 0) {
      stop();
      return fail(Error::protocol("the board offers no Y16 160x122 or 160x120 format: " + uvcError(rc)));
    }
    if (rc = uvc_start_streaming(handle_, &control, &LibuvcSource::onFrame, this, 0); rc < 0) {
      stop();
      return fail(Error::io("uvc_start_streaming: " + uvcError(rc)));
    }
    streaming_ = true;
    description_ = fmt::format("FLIR Lepton on PureThermal {:04x}:{:04x}{}, Y16 160x{} via libuvc", kVendorId,
                               kProductId, serial_.empty() ? "" : " serial " + serial_, rows_);
    return {};
  }

  void stop() noexcept override {
    if (streaming_) uvc_stop_streaming(handle_);
    streaming_ = false;
    if (handle_ != nullptr) uvc_close(handle_);
    handle_ = nullptr;
    if (device_ != nullptr) uvc_unref_device(device_);
    device_ = nullptr;
    if (context_ != nullptr) uvc_exit(context_);
    context_ = nullptr;
  }

  Expected<bool> next(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept override {
    return mailbox_.take(out, timeout);
  }
  std::string describe() const override { return description_; }
  std::uint64_t framesLost() const noexcept override { return mailbox_.replaced() + mailbox_.oversized(); }

  Expected<std::optional<bool>> tlinearEnabled() override {
    if (handle_ == nullptr) return std::optional<bool>{};
    const auto xu = xuControlFor(kRadTLinearEnable);
    std::uint8_t data[4] = {};
    const int rc = uvc_get_ctrl(handle_, xu->unit, xu->selector, data, sizeof data, UVC_GET_CUR);
    if (rc < 0)
      return fail(Error::io("reading RAD TLinear (XU unit " + std::to_string(xu->unit) + ") failed: " + uvcError(rc)));
    return std::optional<bool>(data[0] != 0 || data[1] != 0 || data[2] != 0 || data[3] != 0);
  }

  Status resetUsb() override {
    stop();
    libusb_context* usb = nullptr;
    if (libusb_init(&usb) < 0) return fail(Error::io("libusb_init failed"));
    libusb_device_handle* h = libusb_open_device_with_vid_pid(usb, kVendorId, kProductId);
    if (h == nullptr) {
      libusb_exit(usb);
      return fail(Error::unavailable("no PureThermal board to reset"));
    }
    const int rc = libusb_reset_device(h);
    libusb_close(h);
    libusb_exit(usb);
    // LIBUSB_ERROR_NOT_FOUND after a reset: the device re-enumerated, as it should.
    if (rc < 0 && rc != LIBUSB_ERROR_NOT_FOUND)
      return fail(Error::io(std::string("libusb_reset_device: ") + libusb_error_name(rc)));
    return {};
  }

 private:
  // libuvc's transfer thread: copy the frame, nothing else (no uvc_* calls).
  static void onFrame(uvc_frame_t* frame, void* user) {
    auto* self = static_cast<LibuvcSource*>(user);
    self->mailbox_.put(static_cast<const std::uint8_t*>(frame->data), frame->data_bytes, static_cast<int>(frame->width),
                       static_cast<int>(frame->height), 2, self->clock_.now(), -1, frame->sequence);
  }

  std::string serial_;
  const hal::Clock& clock_;
  FrameMailbox mailbox_;
  uvc_context_t* context_{nullptr};
  uvc_device_t* device_{nullptr};
  uvc_device_handle_t* handle_{nullptr};
  bool streaming_{false};
  int rows_{kImageRows};
  std::string description_;
};

class V4l2Source final : public LeptonSource {
 public:
  V4l2Source(std::string device, const hal::Clock& clock)
      : capture_(
            std::move(device),
            [] {
              CaptureSettings s;
              s.fourcc = "Y16 ";
              s.sizes = {{kWidth, kImageRows + kTelemetryRows}, {kWidth, kImageRows}};
              s.fps = kFps;
              s.convert_rgb = false;  // else OpenCV makes 8-bit BGR of the radiometry
              s.bytes_per_pixel = 2;
              s.buffer_size = 2;
              return s;
            }(),
            clock) {}

  Status start() override { return capture_.start(); }
  void stop() noexcept override { capture_.stop(); }
  Expected<bool> next(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept override {
    return capture_.next(out, timeout);
  }
  std::string describe() const override { return "FLIR Lepton, " + capture_.describe(); }
  std::uint64_t framesLost() const noexcept override { return capture_.framesLost(); }
  Expected<std::optional<bool>> tlinearEnabled() override { return std::optional<bool>{}; }
  Status resetUsb() override {
    return fail(Error::notSupported("the V4L2 path cannot reset the USB device; lepton-uvc can"));
  }

 private:
  OpenCvCaptureSource capture_;
};

}  // namespace

std::unique_ptr<LeptonSource> makeLibuvcSource(std::string serial, const hal::Clock& clock) {
  return std::make_unique<LibuvcSource>(std::move(serial), clock);
}

std::unique_ptr<LeptonSource> makeV4l2Source(std::string device, const hal::Clock& clock) {
  return std::make_unique<V4l2Source>(std::move(device), clock);
}

}  // namespace usard::drivers::lepton
