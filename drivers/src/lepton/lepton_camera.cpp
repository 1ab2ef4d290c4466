#include "usard/drivers/lepton/lepton_camera.hpp"

#include <cmath>
#include <cstring>

namespace usard::drivers::lepton {
namespace {
constexpr std::size_t kImageBytes = 2 * kWidth * kImageRows;
}  // namespace

LeptonCamera::LeptonCamera(std::string backend, LeptonSourceFactory make_source, LeptonOptions options,
                           Publisher& publisher)
    : backend_(std::move(backend)),
      make_source_(std::move(make_source)),
      options_(options),
      publisher_(publisher),
      mapper_([] {
        DeviceClockOptions o;
        o.device_resolution = std::chrono::milliseconds(1);
        o.capacity = 1024;  // 60 s at 9 Hz, with room
        // An FFC holds frames back for up to a second: not a clock jump.
        o.jump_threshold = std::chrono::milliseconds(1500);
        return o;
      }()) {
  frame_.bytes.reserve(kMaxFrameBytes);
}

LeptonCamera::~LeptonCamera() {
  close();
}

Status LeptonCamera::open() {
  close();
  publisher_.core().setState(hal::DeviceState::kOpening);
  if (publisher_.frameBytes() != kImageBytes) {
    return fail(Error::config("the Lepton 3.5 gives 160x120 frames; devices.thermal_camera says otherwise"));
  }
  auto made = make_source_();
  if (!made) return fail(made.error());
  source_ = std::move(*made);
  if (consecutive_stalls_ >= options_.stalls_before_usb_reset) {
    // The stream has stalled again and again (PureThermal boards are known
    // to stop sending after hours): reset the device before starting.
    consecutive_stalls_ = 0;
    ++counters_.usb_resets;
    if (auto reset = source_->resetUsb(); !reset) {
      publisher_.core().noteError("USB reset failed: " + reset.error().message);
    } else {
      publisher_.core().noteError("stalled repeatedly: USB device reset");
    }
  }
  if (auto started = source_->start(); !started) {
    source_.reset();
    return fail(started.error());
  }
  auto tlinear = source_->tlinearEnabled();
  if (tlinear && tlinear->has_value() && !**tlinear) {
    source_->stop();
    source_.reset();
    return fail(Error::protocol(
        "the Lepton reports TLinear off (RAD 0x4EC0): its Y16 values would be counts, not centi-kelvin; enable "
        "TLinear (a persistent camera setting)"));
  }
  if (!tlinear) publisher_.core().noteError("TLinear not readable: " + tlinear.error().message);
  publisher_.core().health().setDeviceInfo(source_->describe());
  discard_left_ = options_.discard_first_frames;
  tlinear_checked_ = false;
  have_counter_ = false;
  min_counter_step_ = 0;
  uptime_.reset();
  mapper_.reset();
  last_frame_ = publisher_.core().clock().now();
  return {};
}

void LeptonCamera::close() noexcept {
  if (source_) {
    source_->stop();
    source_.reset();
  }
}

hal::StepResult LeptonCamera::step(const std::stop_token& stop) noexcept {
  if (!source_) return hal::StepResult::kFailed;
  const Duration period = durationFromSeconds(1.0 / std::max(0.1, options_.rate_hz));
  auto got = source_->next(frame_, period);
  const TimePoint now = publisher_.core().clock().now();
  if (!got) {
    publisher_.core().noteError("thermal camera lost: " + got.error().message);
    return hal::StepResult::kFailed;
  }
  if (!*got) {
    if (now - last_frame_ > options_.watchdog) {
      ++counters_.stalls;
      ++consecutive_stalls_;
      publisher_.core().noteError("no thermal frame for " + std::to_string(toSeconds(now - last_frame_)) +
                                  " s: re-opening");
      return hal::StepResult::kFailed;
    }
    return hal::StepResult::kOk;
  }
  last_frame_ = now;
  const FrameLayout layout = classifyFrame(frame_.bytes.size(), frame_.width, frame_.height);
  if (layout == FrameLayout::kInvalid) {
    ++counters_.wrong_size;
    publisher_.core().noteError("a " + std::to_string(frame_.width) + "x" + std::to_string(frame_.height) +
                                " frame of " + std::to_string(frame_.bytes.size()) +
                                " bytes (short transfer?): dropped");
    publisher_.core().countDeviceDrops(1);
    return hal::StepResult::kOk;
  }
  if (discard_left_ > 0) {
    --discard_left_;
    ++counters_.discarded;
    return hal::StepResult::kOk;
  }
  std::optional<Telemetry> telemetry;
  if (layout == FrameLayout::kImageWithTelemetry) {
    telemetry = decodeTelemetry(frame_.bytes.data() + kImageBytes);
    telemetry_seen_ = true;
    if (have_counter_ && telemetry->frame_counter != last_counter_) {
      const std::uint32_t step_count = telemetry->frame_counter - last_counter_;  // modulo 2^32
      // Whether the counter steps by one per exported frame or per internal
      // frame (three per exported one at 8.7 Hz) is learnt as the smallest
      // step seen; a longer step is a loss.
      if (step_count < 1'000'000) {
        if (min_counter_step_ == 0 || step_count < min_counter_step_) min_counter_step_ = step_count;
        const std::uint64_t lost = step_count / min_counter_step_ - 1;
        counters_.counter_gaps += lost;
        if (lost > 0) publisher_.core().countDeviceDrops(lost);
      }
    }
    have_counter_ = true;
    last_counter_ = telemetry->frame_counter;
    if (telemetry->ffc == FfcState::kInProgress) {
      ++counters_.ffc_frames;  // the image is frozen while the shutter is closed
      return hal::StepResult::kOk;
    }
  }
  if (!tlinear_checked_) {
    if (looksLikeRawCounts(frame_.bytes.data(), static_cast<std::size_t>(kWidth * kImageRows))) {
      publisher_.core().noteError("thermal pixels are 14-bit counts, not TLinear centi-kelvin: enable TLinear");
      return hal::StepResult::kFailed;
    }
    tlinear_checked_ = true;
  }
  publishFrame(frame_.bytes.data(), telemetry, stop);
  return hal::StepResult::kOk;
}

void LeptonCamera::publishFrame(const std::uint8_t* image, std::optional<Telemetry> telemetry,
                                const std::stop_token& stop) noexcept {
  std::int64_t device_ns = frame_.device_time_ns >= 0 ? frame_.device_time_ns : toNanos(frame_.arrival);
  TimePoint sample_time = frame_.arrival;
  hal::DeviceHealth& health = publisher_.core().health();
  if (telemetry) {
    device_ns = uptime_.unwrap(telemetry->uptime_ms) * 1'000'000;
    mapper_.add(device_ns, frame_.arrival);
    sample_time = *mapper_.toHost(device_ns);
    health.clock_source.store(hal::ClockSource::kStream, std::memory_order_relaxed);
    health.clock_drift_ppm.store(mapper_.driftEstimated() ? mapper_.driftPpm() : std::nan(""),
                                 std::memory_order_relaxed);
    health.clock_jitter_ms.store(mapper_.meanExcessDelayS() * 1e3, std::memory_order_relaxed);
    health.clock_jumps.store(mapper_.jumps(), std::memory_order_relaxed);
  }
  std::byte* pixels = publisher_.beginFrame();
  if (pixels == nullptr) {
    publisher_.core().countOverflow();  // the detector holds every buffer
    return;
  }
  std::memcpy(pixels, image, kImageBytes);
  hal::FrameRef& draft = publisher_.draft();
  draft.telemetry_frame_counter = telemetry ? telemetry->frame_counter : static_cast<std::uint32_t>(frame_.sequence);
  draft.exposure_s = 0.0F;
  if (publisher_.publish(sample_time, device_ns, stop)) {
    ++counters_.frames;
    consecutive_stalls_ = 0;
    publisher_.advanceWatermark(sample_time);
  }
}

}  // namespace usard::drivers::lepton
