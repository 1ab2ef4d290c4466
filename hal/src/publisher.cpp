#include "usard/hal/publisher.hpp"

#include <algorithm>
#include <cmath>

namespace usard::hal {
namespace {
constexpr auto kRateWindow = std::chrono::seconds(2);

std::size_t rateCapacity(double nominal_rate_hz) {
  const double events = std::max(1.0, nominal_rate_hz) * 2.0 * 2.0 + 8.0;  // window x 2 headroom
  return static_cast<std::size_t>(std::ceil(events));
}
}  // namespace

PublisherCore::PublisherCore(DeviceId id, DeviceHealth& health, const Clock& clock, double nominal_rate_hz)
    : id_(id), health_(health), clock_(clock), rate_(kRateWindow, rateCapacity(nominal_rate_hz)) {}

void PublisherCore::stamp(SampleHeader& header, TimePoint sample_time, std::int64_t device_time_ns) noexcept {
  header.sample_time = sample_time;
  header.device_time_ns = device_time_ns;
  header.sequence = sequence_++;
  header.device = id_;
  header.error_count = health_.errors.load(std::memory_order_relaxed);
  header.drop_count = device_drops_ + overflows_;
}

void PublisherCore::recordArrival() noexcept {
  const TimePoint now = clock_.now();
  rate_.addEvent(now);
  health_.samples.fetch_add(1, std::memory_order_relaxed);
  health_.last_sample_arrival_ns.store(toNanos(now), std::memory_order_relaxed);
  health_.rate_hz.store(rate_.rateHz(now), std::memory_order_relaxed);
  if (health_.state.load(std::memory_order_relaxed) != DeviceState::kStreaming) setState(DeviceState::kStreaming);
}

void PublisherCore::countOverflow() noexcept {
  ++overflows_;
  health_.overflows.fetch_add(1, std::memory_order_relaxed);
}

void PublisherCore::countDeviceDrops(std::uint64_t n) noexcept {
  device_drops_ += n;
  health_.drops.fetch_add(n, std::memory_order_relaxed);
}

FramePublisher::FramePublisher(DeviceId id, FrameExchange& exchange, DeviceHealth& health, const Clock& clock,
                               double nominal_rate_hz, PixelFormat format, int width, int height)
    : ProgressNotifier(exchange.progress, exchange.doorbell),
      core_(id, health, clock, nominal_rate_hz),
      exchange_(exchange),
      frame_bytes_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                   static_cast<std::size_t>(bytesPerPixel(format))) {
  draft_.format = format;
  draft_.width = width;
  draft_.height = height;
  draft_.stride_bytes = width * bytesPerPixel(format);
}

std::byte* FramePublisher::beginFrame() noexcept {
  if (current_) return exchange_.writablePixels(*current_);
  current_ = exchange_.acquire();
  if (!current_) return nullptr;
  return exchange_.writablePixels(*current_);
}

void FramePublisher::abandonFrame() noexcept {
  if (current_) exchange_.abandon(*current_);
  current_.reset();
}

bool FramePublisher::publish(TimePoint sample_time, std::int64_t device_time_ns, const std::stop_token& stop) noexcept {
  if (!current_) return false;
  if (core_.clock().isFreeRunning()) {
    while (!exchange_.hasRoom()) {
      if (stop.stop_requested()) {
        abandonFrame();
        return false;
      }
      std::this_thread::sleep_for(kBackpressurePoll);
    }
  }
  core_.stamp(draft_.header, sample_time, device_time_ns);
  draft_.buffer = *current_;
  if (tap_ != nullptr) tap_->offer(draft_, exchange_.writablePixels(*current_), stop);
  current_.reset();
  const bool dropped_oldest = exchange_.publish(draft_);
  core_.recordArrival();
  if (dropped_oldest) core_.countOverflow();
  return true;
}

}  // namespace usard::hal
