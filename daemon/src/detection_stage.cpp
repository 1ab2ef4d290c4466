#include "usard/daemon/detection_stage.hpp"

#include <cerrno>
#include <system_error>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <exception>

#include "usard/core/time_ordered_merge.hpp"
#include "usard/daemon/task_pool.hpp"

namespace usard::daemon {
namespace {
constexpr auto kIdleWait = std::chrono::milliseconds(50);
/// Detection is best effort: fusion, SLAM and the devices come first when
/// the CPU is short.
constexpr int kDetectionNice = 5;
}  // namespace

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
                               const hal::VisualCameraOptions& visual_options,
                               const hal::ThermalCameraOptions& thermal_options, hal::Doorbell& doorbell)
    : inputs_{{visual, std::nullopt}, {thermal, std::nullopt}},
      out_(out),
      thermal_detector_(thermal_options.width, thermal_options.height, config.thermal),
      doorbell_(doorbell) {
  const PeopleDetectionConfig& people = config.people;
  people_info_.enabled = people.enabled && people.loaded != nullptr;
  if (!people_info_.enabled) return;
  people_pool_ = std::make_unique<TaskPool>(people.threads, kDetectionNice, "usard-hog");
  detection::HogEngineChoice choice = detection::makeHogEngine(people.backend, *people.loaded, people_pool_.get());
  people_ = std::move(choice.engine);
  people_info_.requested_backend = std::string(detection::hogBackendName(people.backend));
  people_info_.backend = std::string(people_->name());
  people_info_.fallback_reason = choice.fallback_reason;
  people_info_.model = people.model;
  people_info_.calibrated = people.loaded->calibration.has_value();
  people_calibration_ = people.loaded->calibration;
  people_options_ = people.detect;
  people_nms_iou_ = people.nms_iou;
  if (people.max_rate_hz > 0) people_period_ = durationFromSeconds(1.0 / people.max_rate_hz);
  windows_.reserve(4096);
  // Warm up: the detector's level buffers grow on their first frame.
  const cv::Mat blank(std::max(1, visual_options.height), std::max(1, visual_options.width), CV_8UC3,
                      cv::Scalar::all(0));
  if (const Status st = people_->detect(blank, people_options_, windows_); !st) {
    spdlog::warn("people detector: warm-up frame failed: {}", st.error().message);
  }
  windows_.clear();
  if (!choice.fallback_reason.empty()) {
    spdlog::warn("people detector: backend '{}' asked for, running on '{}': {}", people_info_.requested_backend,
                 people_info_.backend, choice.fallback_reason);
  } else {
    spdlog::info("people detector: model {} on the {} backend, {} thread(s)", people.model, people_info_.backend,
                 people.threads);
  }
}

DetectionStage::~DetectionStage() = default;

void DetectionStage::startBatch(hal::DetectionBatch& batch, hal::DetectionBatch::Source source,
                                const hal::FrameRef& frame) noexcept {
  batch.source = source;
  batch.analysed = true;
  batch.camera = frame.header.device;
  batch.frame_sequence = frame.header.sequence;
  batch.image_width = frame.width;
  batch.image_height = frame.height;
}

void DetectionStage::analyseVisual(const hal::FrameRef& frame, const std::stop_token& stop) noexcept {
  if (!people_ || frame.format != hal::PixelFormat::kRgb8) return;
  // Rate limit by sample time, so that a simulated run skips the same frames
  // every time.
  // (A millisecond of slack: frames a period apart may stamp a hair early.)
  if (last_people_frame_ &&
      frame.header.sample_time + std::chrono::milliseconds(1) < *last_people_frame_ + people_period_) {
    return;
  }
  last_people_frame_ = frame.header.sample_time;
  const auto started = std::chrono::steady_clock::now();
  // The camera's RGB order as it comes: HOG takes each pixel's strongest
  // channel gradient, which does not depend on the channel order.
  // A read-only view: the detector only reads its input.
  const cv::Mat image(frame.height, frame.width, CV_8UC3,
                      const_cast<std::byte*>(inputs_[0].exchange.pixels(frame.buffer)),  // NOLINT: read-only use
                      static_cast<std::size_t>(frame.stride_bytes));
  bool failed = false;
  try {
    if (const Status st = people_->detect(image, people_options_, windows_); !st) {
      failed = true;
      if (people_errors_.load(std::memory_order_relaxed) == 0) {
        spdlog::error("people detector ({}): {}", people_info_.backend, st.error().message);
      }
    }
    detection::groupWindows(windows_, image.size(), {detection::HogGrouping::kNms, people_nms_iou_, 0, 0.0});
  } catch (const std::exception& e) {
    failed = true;
    windows_.clear();
    if (people_errors_.load(std::memory_order_relaxed) == 0) spdlog::error("people detector: {}", e.what());
  }
  if (failed) people_errors_.fetch_add(1, std::memory_order_relaxed);
  hal::DetectionBatch& batch = out_.draft();
  startBatch(batch, hal::DetectionBatch::Source::kVisual, frame);
  batch.analysed = !failed;
  // NMS leaves the windows best first: the batch keeps the best ones.
  batch.found = static_cast<std::uint32_t>(windows_.size());
  batch.count = static_cast<std::uint32_t>(std::min(windows_.size(), batch.detections.size()));
  for (std::size_t i = 0; i < batch.count; ++i) {
    const detection::HogWindow& w = windows_[i];
    hal::Detection& d = batch.detections[i];
    d = {};
    d.object_class = hal::ObjectClass::kVictim;
    d.kind = hal::Detection::Kind::kPerson;
    d.x_px = static_cast<float>(w.box.x);
    d.y_px = static_cast<float>(w.box.y);
    d.width_px = static_cast<float>(w.box.width);
    d.height_px = static_cast<float>(w.box.height);
    d.center_x_px = d.x_px + 0.5F * d.width_px;
    d.center_y_px = d.y_px + 0.5F * d.height_px;
    d.score = static_cast<float>(w.score);
    d.probability = people_calibration_ ? static_cast<float>(people_calibration_->probability(w.score)) : -1.0F;
    if (d.probability >= 0.0F) d.visual_score = d.probability;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  batch.processing_time_s = static_cast<float>(seconds);
  last_people_s_.store(seconds, std::memory_order_relaxed);
  people_frames_.fetch_add(1, std::memory_order_relaxed);
  (void)out_.publish(frame.header.sample_time, frame.header.device_time_ns, stop);
}

void DetectionStage::analyseThermal(const hal::FrameRef& frame, const std::stop_token& stop) noexcept {
  const auto started = std::chrono::steady_clock::now();
  const auto* pixels = reinterpret_cast<const std::uint16_t*>(  // NOLINT: the pool buffer holds Y16 pixels
      inputs_[1].exchange.pixels(frame.buffer));
  std::array<ThermalBlob, hal::DetectionBatch::kMaxDetections> blobs{};
  const std::size_t found =
      thermal_detector_.detect({pixels, frame.width, frame.height, frame.stride_bytes / 2}, blobs);
  hal::DetectionBatch& batch = out_.draft();
  startBatch(batch, hal::DetectionBatch::Source::kThermal, frame);
  batch.found = static_cast<std::uint32_t>(found);
  batch.count = static_cast<std::uint32_t>(std::min(found, blobs.size()));
  for (std::size_t i = 0; i < batch.count; ++i) {
    const ThermalBlob& b = blobs[i];
    hal::Detection& d = batch.detections[i];
    d = {};
    d.object_class = hal::ObjectClass::kVictim;
    d.kind = hal::Detection::Kind::kHotspot;
    d.x_px = static_cast<float>(b.min_x);
    d.y_px = static_cast<float>(b.min_y);
    d.width_px = static_cast<float>(b.max_x - b.min_x + 1);
    d.height_px = static_cast<float>(b.max_y - b.min_y + 1);
    d.center_x_px = static_cast<float>(b.centroid_x);
    d.center_y_px = static_cast<float>(b.centroid_y);
    d.score = static_cast<float>(b.max_celsius);
    d.area_px = static_cast<float>(b.area_px);
    d.mean_celsius = static_cast<float>(b.mean_celsius);
    d.max_celsius = static_cast<float>(b.max_celsius);
    d.hotter_border_share = static_cast<float>(b.hotter_border_share);
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  batch.processing_time_s = static_cast<float>(seconds);
  last_processing_s_.store(seconds, std::memory_order_relaxed);
  (void)out_.publish(frame.header.sample_time, frame.header.device_time_ns, stop);
}

void DetectionStage::run(const std::stop_token& stop) noexcept {
  nameThisThread("usard-detect");
  if (!lowerThisThreadsPriority(kDetectionNice)) {
    spdlog::warn("detection: cannot lower the thread's priority: {}",
                 std::error_code(errno, std::generic_category()).message());
  }
  out_.core().setState(hal::DeviceState::kStreaming);
  while (!stop.stop_requested()) {
    const std::uint32_t ticket = doorbell_.ticket();
    const std::array<MergeSource, 2> views{inputs_[0].view(), inputs_[1].view()};
    if (const auto next = selectNextSource(views)) {
      Input& input = inputs_[*next];
      const hal::FrameRef frame = *input.pending;
      input.pending.reset();
      // Every batch before this frame is out: fusion need not wait for the
      // analysis (the people detector's tens of ms) to go on up to it.
      out_.advanceWatermark(frame.header.sample_time);
      if (*next == 1) {
        analyseThermal(frame, stop);
        thermal_frames_.fetch_add(1, std::memory_order_relaxed);
      } else {
        // Without the people detector the frame is only counted.
        analyseVisual(frame, stop);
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
