#include "usard/daemon/detection_stage.hpp"

#include <algorithm>
#include <array>
#include <chrono>

#include "usard/core/time_ordered_merge.hpp"

namespace usard::daemon {
namespace {
constexpr auto kIdleWait = std::chrono::milliseconds(50);
}

MergeSource DetectionStage::Input::view() noexcept {
  MergeSource v;
  // Progress first, then the ring: a frame pushed before its producer's
  // watermark or end is then never missed.
  v.finished = exchange.progress.finished();
  v.watermark = exchange.progress.watermark();
  if (!pending) {
    hal::FrameRef frame;
    if (exchange.tryPop(frame)) pending = frame;
  }
  if (pending) v.head = pending->header.sample_time;
  return v;
}

DetectionStage::DetectionStage(hal::FrameExchange& visual, hal::FrameExchange& thermal,
                               hal::SensorPublisher<hal::DetectionBatch>& out, const DetectionConfig& config,
                               const hal::ThermalCameraOptions& thermal_options, hal::Doorbell& doorbell)
    : inputs_{{visual, std::nullopt}, {thermal, std::nullopt}},
      out_(out),
      thermal_detector_(thermal_options.width, thermal_options.height, config.thermal),
      doorbell_(doorbell) {}

void DetectionStage::analyseThermal(const hal::FrameRef& frame, const std::stop_token& stop) noexcept {
  const auto started = std::chrono::steady_clock::now();
  const auto* pixels = reinterpret_cast<const std::uint16_t*>(  // NOLINT: the pool buffer holds Y16 pixels
      inputs_[1].exchange.pixels(frame.buffer));
  std::array<ThermalBlob, hal::DetectionBatch::kMaxHotspots> blobs{};
  const std::size_t found =
      thermal_detector_.detect({pixels, frame.width, frame.height, frame.stride_bytes / 2}, blobs);
  hal::DetectionBatch& batch = out_.draft();
  batch.source = hal::DetectionBatch::Source::kThermal;
  batch.hotspot_count = static_cast<std::uint32_t>(found);
  const std::size_t kept = std::min(found, blobs.size());
  for (std::size_t i = 0; i < kept; ++i) {
    batch.hotspots[i] = {static_cast<float>(blobs[i].centroid_x), static_cast<float>(blobs[i].centroid_y),
                         static_cast<float>(blobs[i].area_px), static_cast<float>(blobs[i].mean_celsius),
                         static_cast<float>(blobs[i].max_celsius)};
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  batch.processing_time_s = static_cast<float>(seconds);
  last_processing_s_.store(seconds, std::memory_order_relaxed);
  (void)out_.publish(frame.header.sample_time, frame.header.device_time_ns, stop);
}

void DetectionStage::run(const std::stop_token& stop) noexcept {
  out_.core().setState(hal::DeviceState::kStreaming);
  while (!stop.stop_requested()) {
    const std::uint32_t ticket = doorbell_.ticket();
    const std::array<MergeSource, 2> views{inputs_[0].view(), inputs_[1].view()};
    if (const auto next = selectNextSource(views)) {
      Input& input = inputs_[*next];
      const hal::FrameRef frame = *input.pending;
      input.pending.reset();
      if (*next == 1) {
        analyseThermal(frame, stop);
        thermal_frames_.fetch_add(1, std::memory_order_relaxed);
      } else {
        // No visual analyser is configured in this build; the frame is
        // accounted for and its buffer goes straight back.
        visual_frames_.fetch_add(1, std::memory_order_relaxed);
      }
      input.exchange.release(frame.buffer);
      continue;
    }
    // Nothing may go yet: tell fusion how far detections are complete.
    bool all_done = true;
    TimePoint complete_until = TimePoint::max();
    for (const MergeSource& v : views) {
      if (v.finished && !v.head) continue;
      all_done = false;
      complete_until = std::min(complete_until, v.head ? *v.head : v.watermark);
    }
    if (all_done) {
      out_.finish();
      out_.core().setState(hal::DeviceState::kFinished);
      return;
    }
    out_.advanceWatermark(complete_until);
    doorbell_.waitFor(ticket, kIdleWait);
  }
}

}  // namespace usard::daemon
