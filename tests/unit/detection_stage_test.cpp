// The detection stage's people detector: visual frames in, DetectionBatches
// with the HOG detector's NMS-grouped windows out, rate-limited by sample
// time, with the model's calibration.

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "manual_clock.hpp"
#include "usard/daemon/detection_stage.hpp"

namespace usard::daemon {
namespace {

constexpr int kWidth = 640, kHeight = 480;

/// A PETS 2009 frame at the camera's size, in the camera's RGB order.
cv::Mat petsFrame() {
  cv::VideoCapture video(USARD_SOURCE_DIR "/../shared/data/pets09-s2l1/vtest.avi");
  cv::Mat frame, small, rgb;
  for (int i = 0; i <= 100; ++i) video.read(frame);
  if (frame.empty()) return {};
  cv::resize(frame, small, {kWidth, kHeight}, 0, 0, cv::INTER_AREA);
  cv::cvtColor(small, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

struct Rig {
  hal::Doorbell detection_bell, fusion_bell;
  hal::FrameExchange visual{4, kWidth* kHeight * 3, detection_bell};
  hal::FrameExchange thermal{4, 160 * 120 * 2, detection_bell};
  hal::SensorStream<hal::DetectionBatch> stream{16, fusion_bell};
  hal::DeviceHealth health;
  testing::ManualClock clock;
  hal::SensorPublisher<hal::DetectionBatch> out{hal::DeviceId::fromString("detector"), stream, health, clock, 10.0};
  std::uint64_t next_sequence{0};

  void sendVisual(const cv::Mat& rgb, double t_s) {
    const auto buffer = visual.acquire();
    ASSERT_TRUE(buffer);
    std::memcpy(visual.writablePixels(*buffer), rgb.data, rgb.total() * rgb.elemSize());
    hal::FrameRef f;
    f.buffer = *buffer;
    f.width = rgb.cols;
    f.height = rgb.rows;
    f.stride_bytes = static_cast<std::int32_t>(rgb.step);
    f.format = hal::PixelFormat::kRgb8;
    f.header.sample_time = TimePoint{} + durationFromSeconds(t_s);
    f.header.device = hal::DeviceId::fromString("visual0");
    f.header.sequence = next_sequence++;
    EXPECT_FALSE(visual.publish(f));
  }
  /// Runs the stage until both cameras have finished and everything went.
  std::vector<hal::DetectionBatch> run(const DetectionConfig& config) {
    visual.progress.finish();
    thermal.progress.finish();
    hal::VisualCameraOptions visual_options;
    hal::ThermalCameraOptions thermal_options;
    DetectionStage stage(visual, thermal, out, config, visual_options, thermal_options, detection_bell);
    std::jthread thread([&stage](const std::stop_token& st) { stage.run(st); });
    thread.join();
    std::vector<hal::DetectionBatch> batches;
    hal::DetectionBatch b;
    while (stream.ring.tryPop(b)) batches.push_back(b);
    people_frames = stage.peopleFrames();
    backend = stage.peopleDetector().backend;
    return batches;
  }
  std::uint64_t people_frames{0};
  std::string backend;
};

DetectionConfig peopleConfig(const detection::HogModel& model, double max_rate_hz) {
  DetectionConfig c;
  c.people.enabled = true;
  c.people.backend = detection::HogBackend::kCpu;
  c.people.loaded = std::make_shared<const detection::HogModel>(model);
  c.people.max_rate_hz = max_rate_hz;
  return c;
}

TEST(DetectionStage, PeopleAreTheDetectorsGroupedWindowsWithTheModelsProbability) {
  const cv::Mat rgb = petsFrame();
  ASSERT_FALSE(rgb.empty()) << "cannot read the PETS video";
  detection::HogModel model = detection::HogModel::openCvDefaultPeople();
  model.calibration = detection::PlattCalibration{-3.0, 1.0};
  // What the stage must report: the detector's windows after NMS, best first.
  detection::HogDetector reference(model);
  std::vector<detection::HogWindow> expected;
  reference.detect(rgb, {}, expected);
  detection::groupWindows(expected, rgb.size(), {detection::HogGrouping::kNms, 0.5, 0, 0.0});
  std::sort(expected.begin(), expected.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  ASSERT_GE(expected.size(), 2U) << "the frame shows several people";

  Rig rig;
  // 15 Hz frames, at most 5 Hz detected: the frames at 0 and 0.2 s only.
  for (int i = 0; i < 4; ++i) rig.sendVisual(rgb, i / 15.0);
  const auto batches = rig.run(peopleConfig(model, 5.0));
  EXPECT_EQ(rig.backend, "cpu");
  EXPECT_EQ(rig.people_frames, 2U);
  ASSERT_EQ(batches.size(), 2U);
  for (const hal::DetectionBatch& b : batches) {
    EXPECT_EQ(b.source, hal::DetectionBatch::Source::kVisual);
    EXPECT_EQ(b.camera.view(), "visual0");
    EXPECT_EQ(b.image_width, rgb.cols);
    EXPECT_EQ(b.image_height, rgb.rows);
    ASSERT_EQ(b.found, expected.size());
    const std::size_t kept = std::min<std::size_t>(expected.size(), hal::DetectionBatch::kMaxDetections);
    ASSERT_EQ(b.count, kept);
    EXPECT_EQ(b.overflow(), expected.size() - kept);
    for (std::size_t i = 0; i < kept; ++i) {
      const hal::Detection& p = b.detections[i];
      EXPECT_EQ(p.object_class, hal::ObjectClass::kVictim);
      EXPECT_EQ(p.kind, hal::Detection::Kind::kPerson);
      EXPECT_FLOAT_EQ(p.center_x_px, p.x_px + p.width_px / 2);
      EXPECT_EQ(p.x_px, static_cast<float>(expected[i].box.x));
      EXPECT_EQ(p.y_px, static_cast<float>(expected[i].box.y));
      EXPECT_EQ(p.width_px, static_cast<float>(expected[i].box.width));
      EXPECT_EQ(p.height_px, static_cast<float>(expected[i].box.height));
      EXPECT_FLOAT_EQ(p.score, static_cast<float>(expected[i].score));
      EXPECT_FLOAT_EQ(p.probability, static_cast<float>(model.calibration->probability(expected[i].score)));
      EXPECT_GT(p.probability, 0.0F);
      EXPECT_LT(p.probability, 1.0F);
      EXPECT_EQ(p.visual_score, p.probability);
      EXPECT_TRUE(std::isnan(p.thermal_score));
    }
  }
  EXPECT_EQ(toSeconds(batches[1].header.sample_time), 0.2);
  EXPECT_EQ(batches[0].frame_sequence, 0U) << "the camera's own frame numbers";
  EXPECT_EQ(batches[1].frame_sequence, 3U);
}

TEST(DetectionStage, AnUncalibratedModelSaysSoAndADisabledDetectorOnlyCounts) {
  const cv::Mat rgb = petsFrame();
  ASSERT_FALSE(rgb.empty());
  {
    Rig rig;
    rig.sendVisual(rgb, 0.0);
    const auto batches = rig.run(peopleConfig(detection::HogModel::openCvDefaultPeople(), 0.0));
    ASSERT_EQ(batches.size(), 1U);
    ASSERT_GT(batches[0].count, 0U);
    EXPECT_EQ(batches[0].detections[0].probability, -1.0F);
    EXPECT_TRUE(std::isnan(batches[0].detections[0].visual_score)) << "no calibrated score to fuse";
  }
  Rig rig;
  rig.sendVisual(rgb, 0.0);
  EXPECT_TRUE(rig.run(DetectionConfig{}).empty()) << "no detector, no visual batch";
  EXPECT_EQ(rig.people_frames, 0U);
}

}  // namespace
}  // namespace usard::daemon
