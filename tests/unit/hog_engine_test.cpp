// The HOG engines behind one interface: the CPU engine, the CUDA engine
// where a device exists, and the fallback with its reason where none does.

#include <gtest/gtest.h>

#include <opencv2/videoio.hpp>

#include <cmath>
#include <map>
#include <string>
#include <tuple>

#include "hog_test_support.hpp"
#include "usard/core/detection/hog_engine.hpp"

namespace usard::detection {
namespace {

using testing::byBox;
using testing::kPetsVideo;

std::vector<cv::Mat> frames(int count) {
  return testing::petsFrames(count, 150);
}

TEST(HogEngine, BackendNamesParseAndUnknownOnesDoNot) {
  EXPECT_EQ(parseHogBackend("cpu"), HogBackend::kCpu);
  EXPECT_EQ(parseHogBackend("cuda"), HogBackend::kCuda);
  EXPECT_EQ(parseHogBackend("auto"), HogBackend::kAuto);
  EXPECT_FALSE(parseHogBackend("gpu").has_value());
  EXPECT_FALSE(parseHogBackend("").has_value());
  for (const HogBackend b : {HogBackend::kCpu, HogBackend::kCuda, HogBackend::kAuto}) {
    EXPECT_EQ(parseHogBackend(hogBackendName(b)), b);
  }
}

TEST(HogEngine, TheCpuEngineIsTheDetectorItWraps) {
  const auto images = frames(1);
  ASSERT_FALSE(images.empty()) << "cannot read " << kPetsVideo;
  const HogModel model = HogModel::openCvDefaultPeople();
  HogEngineChoice choice = makeHogEngine(HogBackend::kCpu, model, nullptr);
  ASSERT_NE(choice.engine, nullptr);
  EXPECT_EQ(choice.engine->name(), "cpu");
  EXPECT_TRUE(choice.fallback_reason.empty());
  std::vector<HogWindow> from_engine, from_detector;
  HogDetectOptions options;
  ASSERT_TRUE(choice.engine->detect(images[0], options, from_engine));
  HogDetector detector(model, HogNumerics::kFast);
  detector.detect(images[0], options, from_detector);
  ASSERT_FALSE(from_detector.empty());
  ASSERT_EQ(from_engine.size(), from_detector.size());
  for (std::size_t i = 0; i < from_engine.size(); ++i) {
    EXPECT_EQ(from_engine[i].box, from_detector[i].box);
    EXPECT_EQ(from_engine[i].score, from_detector[i].score);
  }
}

// Asking for CUDA where it cannot run gives the CPU and says why; where it
// can, it gives CUDA. Either way the caller gets a working engine.
TEST(HogEngine, CudaOrTheCpuWithTheReason) {
  const HogModel model = HogModel::openCvDefaultPeople();
  for (const HogBackend backend : {HogBackend::kCuda, HogBackend::kAuto}) {
    HogEngineChoice choice = makeHogEngine(backend, model, nullptr);
    ASSERT_NE(choice.engine, nullptr);
    if (choice.engine->name() == "cuda") {
      EXPECT_TRUE(hogCudaBuilt());
      EXPECT_TRUE(choice.fallback_reason.empty());
    } else {
      EXPECT_EQ(choice.engine->name(), "cpu");
      EXPECT_NE(choice.fallback_reason.find("CPU"), std::string::npos) << choice.fallback_reason;
      EXPECT_NE(choice.fallback_reason.find(hogCudaBuilt() ? "device" : "no CUDA engine"), std::string::npos)
          << choice.fallback_reason;
      std::printf("[   NOTE   ] %s\n", choice.fallback_reason.c_str());
    }
  }
}

// The parity test of the CUDA engine: the CPU engine's windows and scores
// on real frames, for both built-in detectors. Stated tolerance: 99.5% of
// the CPU's windows found with a score within 1e-4 (windows right at the
// threshold may fall either side), and no more than 0.5% extra.
TEST(HogCuda, SameWindowsAndScoresAsTheCpuOnPetsFrames) {
  HogEngineChoice cuda = makeHogEngine(HogBackend::kCuda, HogModel::openCvDefaultPeople(), nullptr);
  if (cuda.engine->name() != "cuda") GTEST_SKIP() << "no CUDA engine here: " << cuda.fallback_reason;
  const auto images = frames(4);
  ASSERT_GE(images.size(), 4U);
  for (const HogModel& model : {HogModel::openCvDefaultPeople(), HogModel::openCvDaimlerPeople()}) {
    HogEngineChoice gpu = makeHogEngine(HogBackend::kCuda, model, nullptr);
    HogEngineChoice cpu = makeHogEngine(HogBackend::kCpu, model, nullptr);
    ASSERT_EQ(gpu.engine->name(), "cuda");
    for (const cv::Mat& image : images) {
      for (const cv::Size padding : {cv::Size(0, 0), cv::Size(16, 16)}) {
        HogDetectOptions options;
        options.padding = padding;
        options.hit_threshold = -0.5;
        std::vector<HogWindow> a, b;
        ASSERT_TRUE(cpu.engine->detect(image, options, a));
        const Status st = gpu.engine->detect(image, options, b);
        ASSERT_TRUE(st) << st.error().message;
        const auto expected = byBox(a), actual = byBox(b);
        const auto [matched, worst] = testing::matchWindows(expected, actual);
        EXPECT_GE(matched * 1000, expected.size() * 995) << matched << " of " << expected.size();
        EXPECT_LE(actual.size() * 1000, expected.size() * 1005);
        EXPECT_LT(worst, 1e-4);
        std::printf(
            "CUDA, %dx%d window, padding %d: %zu of %zu CPU windows, %zu of its own; largest score "
            "difference %.3g\n",
            model.parameters.window.width, model.parameters.window.height, padding.width, matched, expected.size(),
            actual.size(), worst);
      }
    }
  }
}

}  // namespace
}  // namespace usard::detection
