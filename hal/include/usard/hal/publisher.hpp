#pragma once

// The one code path through which every backend of a sensor class publishes
// (as PX4's PX4Magnetometer serves both the real and the simulated magnetometer).
// It stamps headers, keeps the health counters, measures the rate and applies
// the stream's overflow policy, so a simulated device and a real one look the
// same downstream.

#include <chrono>
#include <optional>
#include <stop_token>
#include <string_view>
#include <thread>

#include "usard/core/rate_estimator.hpp"
#include "usard/hal/clock.hpp"
#include "usard/hal/device_health.hpp"
#include "usard/hal/frame_exchange.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/sensor_stream.hpp"

namespace usard::hal {

/// Header stamping and health bookkeeping shared by all publishers.
/// Thread contract: used only by its device thread.
class PublisherCore {
 public:
  PublisherCore(DeviceId id, DeviceHealth& health, const Clock& clock, double nominal_rate_hz);

  void stamp(SampleHeader& header, TimePoint sample_time, std::int64_t device_time_ns) noexcept;
  void recordArrival() noexcept;
  void countOverflow() noexcept;
  void countDeviceDrops(std::uint64_t n) noexcept;
  void noteError(std::string_view message) noexcept { health_.noteError(message); }
  void setState(DeviceState s) noexcept { health_.state.store(s, std::memory_order_relaxed); }

  const Clock& clock() const noexcept { return clock_; }
  DeviceHealth& health() noexcept { return health_; }
  const DeviceId& id() const noexcept { return id_; }

 private:
  DeviceId id_;
  DeviceHealth& health_;
  const Clock& clock_;
  RateEstimator rate_;
  std::uint64_t sequence_{0};
  std::uint64_t overflows_{0};
  std::uint64_t device_drops_{0};
};

/// Tells a stream's consumer how far the stream has got, and wakes it.
class ProgressNotifier {
 public:
  ProgressNotifier(StreamProgress& progress, Doorbell& doorbell) : progress_(progress), doorbell_(doorbell) {}

  /// No sample older than `t` will follow.
  void advanceWatermark(TimePoint t) noexcept {
    progress_.advanceWatermark(t);
    doorbell_.ring();
  }
  /// No sample at all will follow.
  void finish() noexcept {
    progress_.finish();
    doorbell_.ring();
  }

 private:
  StreamProgress& progress_;
  Doorbell& doorbell_;
};

/// Sees every sample a publisher stamps, before the sample enters its queue
/// (the recorder). Called on the device thread: it must not allocate, throw
/// or block, except to wait for room in a free-running simulation, which
/// must lose nothing.
template <typename Msg>
class SampleTap {
 public:
  virtual ~SampleTap() = default;
  virtual void offer(const Msg& sample, const std::stop_token& stop) noexcept = 0;
};

/// The same for camera frames; `pixels` holds frame.height rows of
/// frame.stride_bytes and is valid only during the call.
class FrameTap {
 public:
  virtual ~FrameTap() = default;
  virtual void offer(const FrameRef& frame, const std::byte* pixels, const std::stop_token& stop) noexcept = 0;
};

/// How long a free-running simulation waits between checks for room.
inline constexpr auto kBackpressurePoll = std::chrono::microseconds(50);

/// Publisher for fixed-size messages (laser, IMU, wheel encoders) into a FIFO
/// that never drops silently: when the ring is full the sample is counted as
/// an overflow, except in a free-running simulation, which waits instead.
template <typename Msg>
class SensorPublisher : public ProgressNotifier {
 public:
  SensorPublisher(DeviceId id, SensorStream<Msg>& stream, DeviceHealth& health, const Clock& clock,
                  double nominal_rate_hz)
      : ProgressNotifier(stream.progress, stream.doorbell),
        core_(id, health, clock, nominal_rate_hz),
        stream_(stream) {}

  /// The message to fill before publish(). Reused: no allocation per sample.
  Msg& draft() noexcept { return draft_; }

  /// Stamps and pushes the draft. False if it was lost to an overflow or the
  /// thread was asked to stop while waiting for room.
  bool publish(TimePoint sample_time, std::int64_t device_time_ns, const std::stop_token& stop) noexcept {
    if (core_.clock().isFreeRunning()) {
      while (!stream_.ring.hasRoom()) {
        if (stop.stop_requested()) return false;
        std::this_thread::sleep_for(kBackpressurePoll);
      }
    }
    core_.stamp(draft_.header, sample_time, device_time_ns);
    if (tap_ != nullptr) tap_->offer(draft_, stop);
    const bool pushed = stream_.ring.tryPush(draft_);
    // The device delivered either way: its rate and liveness are the
    // device's, and a consumer that falls behind shows as overflows instead
    // of as a stalled device.
    core_.recordArrival();
    if (!pushed) core_.countOverflow();
    stream_.doorbell.ring();
    return pushed;
  }

  PublisherCore& core() noexcept { return core_; }
  /// Before the device thread starts; null for none.
  void setTap(SampleTap<Msg>* tap) noexcept { tap_ = tap; }

 private:
  PublisherCore core_;
  SensorStream<Msg>& stream_;
  Msg draft_{};
  SampleTap<Msg>* tap_{nullptr};
};

/// Publisher for camera frames into a keep-newest FrameExchange. When the
/// detector falls behind, the oldest queued frame is dropped and counted.
class FramePublisher : public ProgressNotifier {
 public:
  FramePublisher(DeviceId id, FrameExchange& exchange, DeviceHealth& health, const Clock& clock, double nominal_rate_hz,
                 PixelFormat format, int width, int height);

  /// Starts a frame: the pixel buffer to fill (width * height * bpp bytes,
  /// rows back to back), or nullptr if no buffer is free.
  std::byte* beginFrame() noexcept;
  FrameRef& draft() noexcept { return draft_; }
  /// Publishes the frame begun by beginFrame().
  bool publish(TimePoint sample_time, std::int64_t device_time_ns, const std::stop_token& stop) noexcept;
  /// Drops the frame begun by beginFrame() (e.g. it arrived corrupt).
  void abandonFrame() noexcept;

  PublisherCore& core() noexcept { return core_; }
  std::size_t frameBytes() const noexcept { return frame_bytes_; }
  /// Before the device thread starts; null for none.
  void setTap(FrameTap* tap) noexcept { tap_ = tap; }

 private:
  FrameTap* tap_{nullptr};
  PublisherCore core_;
  FrameExchange& exchange_;
  FrameRef draft_{};
  std::optional<std::uint32_t> current_;
  std::size_t frame_bytes_;
};

}  // namespace usard::hal
