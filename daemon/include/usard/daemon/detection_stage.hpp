#pragma once

#include <atomic>
#include <memory>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include "usard/core/detection/hog_engine.hpp"
#include "usard/core/thermal_blobs.hpp"
#include "usard/daemon/config.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/frame_exchange.hpp"
#include "usard/hal/publisher.hpp"

namespace usard::daemon {

class TaskPool;

/// The detection stage: takes frames from both cameras in time order, runs
/// the analysers of each, and sends DetectionBatches to fusion. Runs on its
/// own thread. Thermal frames get the body-temperature blob detector; visual
/// frames the HOG people detector, on the configured backend (CPU, CUDA or
/// auto), when it is enabled.
class DetectionStage {
 public:
  /// Builds the people detector (when enabled) and runs it once on a blank
  /// frame of the visual camera's size, so that its buffers exist before
  /// the first real frame.
  DetectionStage(hal::FrameExchange& visual, hal::FrameExchange& thermal,
                 hal::SensorPublisher<hal::DetectionBatch>& out, const DetectionConfig& config,
                 const hal::VisualCameraOptions& visual_options, const hal::ThermalCameraOptions& thermal_options,
                 hal::Doorbell& doorbell);
  ~DetectionStage();
  DetectionStage(const DetectionStage&) = delete;
  DetectionStage& operator=(const DetectionStage&) = delete;

  /// The people detector as it runs: its engine, and why it is not the one
  /// the config asked for (empty when it is). Fixed after construction.
  struct PeopleDetectorInfo {
    bool enabled{false};
    std::string requested_backend;
    std::string backend;
    std::string fallback_reason;
    std::string model;
    bool calibrated{false};
  };
  const PeopleDetectorInfo& peopleDetector() const noexcept { return people_info_; }
  std::uint64_t peopleFrames() const noexcept { return people_frames_.load(std::memory_order_relaxed); }
  std::uint64_t peopleErrors() const noexcept { return people_errors_.load(std::memory_order_relaxed); }
  double lastPeopleSeconds() const noexcept { return last_people_s_.load(std::memory_order_relaxed); }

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
  void analyseVisual(const hal::FrameRef& frame, const std::stop_token& stop) noexcept;
  static void startBatch(hal::DetectionBatch& batch, hal::DetectionBatch::Source source,
                         const hal::FrameRef& frame) noexcept;

  Input inputs_[2];  // 0: visual, 1: thermal
  hal::SensorPublisher<hal::DetectionBatch>& out_;
  ThermalBlobDetector thermal_detector_;
  PeopleDetectorInfo people_info_;
  std::unique_ptr<TaskPool> people_pool_;
  std::unique_ptr<detection::HogEngine> people_;
  std::optional<detection::PlattCalibration> people_calibration_;
  detection::HogDetectOptions people_options_;
  double people_nms_iou_{0.5};
  Duration people_period_{};  ///< from max_rate_hz; zero: every frame
  std::optional<TimePoint> last_people_frame_;
  std::vector<detection::HogWindow> windows_;  ///< reused: no allocation per frame once grown
  std::atomic<std::uint64_t> people_frames_{0};
  std::atomic<std::uint64_t> people_errors_{0};
  std::atomic<double> last_people_s_{0};
  hal::Doorbell& doorbell_;
  std::atomic<std::uint64_t> visual_frames_{0};
  std::atomic<std::uint64_t> thermal_frames_{0};
  std::atomic<double> last_processing_s_{0};
};

}  // namespace usard::daemon
