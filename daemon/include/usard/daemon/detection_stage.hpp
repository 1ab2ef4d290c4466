#pragma once

#include <atomic>
#include <optional>
#include <stop_token>

#include "usard/core/thermal_blobs.hpp"
#include "usard/daemon/config.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/frame_exchange.hpp"
#include "usard/hal/publisher.hpp"

namespace usard::daemon {

/// The detection stage: takes frames from both cameras in time order, runs
/// the analysers of each, and sends DetectionBatches to fusion. Runs on its
/// own thread. Thermal frames get the body-temperature blob detector; the
/// visual camera's HOG detectors plug in beside it.
class DetectionStage {
 public:
  DetectionStage(hal::FrameExchange& visual, hal::FrameExchange& thermal,
                 hal::SensorPublisher<hal::DetectionBatch>& out, const DetectionConfig& config,
                 const hal::ThermalCameraOptions& thermal_options, hal::Doorbell& doorbell);

  /// Thread body; returns when stopped or when both cameras have finished.
  void run(const std::stop_token& stop) noexcept;

  std::uint64_t visualFrames() const noexcept { return visual_frames_.load(std::memory_order_relaxed); }
  std::uint64_t thermalFrames() const noexcept { return thermal_frames_.load(std::memory_order_relaxed); }
  double lastProcessingSeconds() const noexcept { return last_processing_s_.load(std::memory_order_relaxed); }

 private:
  struct Input {
    hal::FrameExchange& exchange;
    std::optional<hal::FrameRef> pending;
    MergeSource view() noexcept;
  };
  void analyseThermal(const hal::FrameRef& frame, const std::stop_token& stop) noexcept;

  Input inputs_[2];  // 0: visual, 1: thermal
  hal::SensorPublisher<hal::DetectionBatch>& out_;
  ThermalBlobDetector thermal_detector_;
  hal::Doorbell& doorbell_;
  std::atomic<std::uint64_t> visual_frames_{0};
  std::atomic<std::uint64_t> thermal_frames_{0};
  std::atomic<double> last_processing_s_{0};
};

}  // namespace usard::daemon
