#pragma once

// The FLIR Lepton 3.5 on a PureThermal board, as a hal::ThermalCamera: a
// session over a LeptonSource (libuvc, or the kernel's uvcvideo through
// OpenCV's V4L2 backend), publishing through the thermal camera's HAL path.
//
// open(): (after repeated stalls, a USB reset first) start the source,
// which negotiates Y16 160x122 (telemetry) or else 160x120; read TLinear
// where the transport can ask, and refuse a camera that reports it off.
// step(): take the next frame, waiting at most one period; frames of the
// wrong size (short transfers) are counted and dropped, as are the first
// few after a start; with telemetry, the frame counter gives the losses,
// the uptime is the device clock (mapped onto the daemon's by the
// minimum-delay estimator), and frames during a flat-field correction
// (frozen) are skipped. The first good frame must be TLinear centi-kelvin,
// not 14-bit counts. No frame for `watchdog` fails the session: the
// runner re-opens it with backoff.

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "usard/core/device_clock.hpp"
#include "usard/drivers/frame_source.hpp"
#include "usard/drivers/lepton/lepton_codec.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::drivers::lepton {

/// The transport, with what a Lepton needs beyond frames.
class LeptonSource : public FrameSource {
 public:
  /// RAD TLinear enable (0x4EC0) through the UVC extension unit; nullopt
  /// where this transport cannot ask (the V4L2 fallback).
  virtual Expected<std::optional<bool>> tlinearEnabled() = 0;
  /// The last resort after repeated stalls: reset the USB device (the
  /// source is stopped).
  virtual Status resetUsb() = 0;
};

using LeptonSourceFactory = std::function<Expected<std::unique_ptr<LeptonSource>>()>;

struct LeptonOptions {
  double rate_hz{8.7};
  int discard_first_frames{3};                 ///< the first frames after a start can be short or stale
  Duration watchdog{std::chrono::seconds(2)};  ///< an auto-FFC freezes the stream for up to ~1 s
  int stalls_before_usb_reset{3};
};

class LeptonCamera final : public hal::ThermalCamera {
 public:
  LeptonCamera(std::string backend, LeptonSourceFactory make_source, LeptonOptions options, Publisher& publisher);
  ~LeptonCamera() override;

  std::string_view backendName() const noexcept override { return backend_; }
  Status open() override;
  hal::StepResult step(const std::stop_token& stop) noexcept override;
  void close() noexcept override;

  struct Counters {
    std::uint64_t frames{0};        ///< published
    std::uint64_t wrong_size{0};    ///< short or corrupt transfers dropped
    std::uint64_t discarded{0};     ///< after a start
    std::uint64_t ffc_frames{0};    ///< frozen by a flat-field correction
    std::uint64_t counter_gaps{0};  ///< frames the telemetry counter says were lost
    std::uint64_t stalls{0};        ///< watchdog expiries
    std::uint64_t usb_resets{0};
  };
  const Counters& counters() const noexcept { return counters_; }
  bool hasTelemetry() const noexcept { return telemetry_seen_; }

 private:
  void publishFrame(const std::uint8_t* image, std::optional<Telemetry> telemetry,
                    const std::stop_token& stop) noexcept;

  std::string backend_;
  LeptonSourceFactory make_source_;
  LeptonOptions options_;
  Publisher& publisher_;
  std::unique_ptr<LeptonSource> source_;
  CapturedFrame frame_;
  Counters counters_;
  int consecutive_stalls_{0};
  int discard_left_{0};
  bool tlinear_checked_{false};
  bool telemetry_seen_{false};
  bool have_counter_{false};
  std::uint32_t last_counter_{0};
  std::uint32_t min_counter_step_{0};
  TimePoint last_frame_{};
  CounterUnwrapper uptime_{32};
  DeviceClockMapper mapper_;
};

}  // namespace usard::drivers::lepton
