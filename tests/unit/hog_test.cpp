// The HOG engine against cv::HOGDescriptor on real PETS 2009 frames:
// descriptors, raw detection windows and their scores; model files; and
// images of every awkward size.

#include <gtest/gtest.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <tuple>

#include "hog_test_support.hpp"
#include "usard/core/detection/evaluation.hpp"
#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/hog_opencv.hpp"
#include "usard/core/detection/resize.hpp"

namespace usard::detection {
namespace {

using testing::kPetsVideo;

/// Frames 1, 101, 201 and 301 of the PETS video.
const std::vector<cv::Mat>& petsFrames() {
  static const std::vector<cv::Mat> frames = testing::petsFrames(4, 100);
  return frames;
}

cv::HOGDescriptor openCvFor(const HogModel& m) {
  // The reference on one thread: OpenCV 4.6's multi-threaded
  // detectMultiScale does not give the same windows every run.
  cv::setNumThreads(1);
  return toOpenCvDescriptor(m);
}

// kExact must equal OpenCV bit for bit; kFast to float rounding.
TEST(HogDescriptor, EqualsOpenCvsComputeOnRealFrames) {
  ASSERT_FALSE(petsFrames().empty()) << "cannot read " << kPetsVideo;
  for (const HogNumerics numerics : {HogNumerics::kExact, HogNumerics::kFast}) {
    const bool exact = numerics == HogNumerics::kExact;
    HogDetector ours(HogModel::openCvDefaultPeople(), numerics);
    const cv::HOGDescriptor theirs = openCvFor(ours.model());
    for (const bool grey : {false, true}) {
      // A region with people in it, as its own image.
      cv::Mat image = petsFrames()[0](cv::Rect(200, 100, 200, 300)).clone();
      if (grey) cv::cvtColor(image, image, cv::COLOR_BGR2GRAY);
      std::vector<float> expected, actual;
      theirs.compute(image, expected, cv::Size(8, 8), cv::Size(16, 16));
      ours.compute(image, {8, 8}, {16, 16}, actual);
      ASSERT_EQ(actual.size(), expected.size());
      double worst = 0.0;
      std::size_t differing = 0;
      for (std::size_t i = 0; i < actual.size(); ++i) {
        const double d = std::fabs(static_cast<double>(actual[i]) - expected[i]);
        worst = std::max(worst, d);
        if (d > 0.0) ++differing;
      }
      if (exact) {
        EXPECT_EQ(differing, 0U) << (grey ? "grey" : "colour") << ": largest difference " << worst;
      } else {
        EXPECT_LT(worst, 1e-5) << (grey ? "grey" : "colour");
      }
      std::printf("%s, %s: %zu values, %zu differ, largest difference %.3g\n", exact ? "exact" : "fast",
                  grey ? "grey" : "colour", actual.size(), differing, worst);
    }
  }
}

/// Raw windows (finalThreshold 0: no grouping) down to a negative score, so
/// that thousands of windows are compared, not only the few hits.
constexpr double kHitThreshold = -2.0;

testing::WindowScores openCvRawWindows(const cv::HOGDescriptor& hog, const cv::Mat& image, cv::Size padding) {
  std::vector<cv::Rect> boxes;
  std::vector<double> weights;
  hog.detectMultiScale(image, boxes, weights, kHitThreshold, cv::Size(8, 8), padding, 1.05, 0.0, false);
  return testing::byBox(boxes, weights);
}

void expectSameWindows(const HogModel& model, const cv::Mat& image, cv::Size padding, HogNumerics numerics) {
  HogDetector ours(model, numerics);
  const auto expected = openCvRawWindows(openCvFor(model), image, padding);
  HogDetectOptions options;
  options.padding = padding;
  options.hit_threshold = kHitThreshold;
  std::vector<HogWindow> windows;
  ours.detect(image, options, windows);
  const cv::Rect image_rect(0, 0, image.cols, image.rows);
  const auto actual = testing::byBox(windows, &image_rect);
  ASSERT_GT(expected.size(), 500U);
  const auto [matched, worst] = testing::matchWindows(expected, actual);
  // Windows right at the threshold may fall either side of it.
  EXPECT_GE(matched, expected.size() * 99 / 100) << matched << " of " << expected.size() << " matched";
  EXPECT_LE(actual.size(), expected.size() + expected.size() / 100 + 1);
  if (numerics == HogNumerics::kExact) {
    EXPECT_EQ(matched, expected.size());
    EXPECT_EQ(actual.size(), expected.size());
    EXPECT_EQ(worst, 0.0);
  } else {
    EXPECT_LT(worst, 1e-4);
  }
  std::printf("%s, %dx%d window: %zu of %zu OpenCV windows found, %zu of ours; largest score difference %.3g\n",
              numerics == HogNumerics::kExact ? "exact" : "fast", model.parameters.window.width,
              model.parameters.window.height, matched, expected.size(), actual.size(), worst);
}

TEST(HogDetector, RawWindowsAndScoresMatchOpenCvOnRealFrames) {
  ASSERT_GE(petsFrames().size(), 2U);
  for (const HogNumerics numerics : {HogNumerics::kExact, HogNumerics::kFast}) {
    expectSameWindows(HogModel::openCvDefaultPeople(), petsFrames()[0], {0, 0}, numerics);
    expectSameWindows(HogModel::openCvDaimlerPeople(), petsFrames()[1], {0, 0}, numerics);
    expectSameWindows(HogModel::openCvDefaultPeople(), petsFrames()[1], {16, 16}, numerics);
  }
}

TEST(HogDetector, OpenCvGroupingGivesDetectMultiScalesDetections) {
  ASSERT_GE(petsFrames().size(), 3U);
  for (const HogModel& model : {HogModel::openCvDefaultPeople(), HogModel::openCvDaimlerPeople()}) {
    const cv::Mat& frame = petsFrames()[2];
    const cv::HOGDescriptor theirs = openCvFor(model);
    std::vector<cv::Rect> expected;
    std::vector<double> expected_scores;
    theirs.detectMultiScale(frame, expected, expected_scores, 0.0, cv::Size(8, 8), cv::Size(0, 0), 1.05, 2.0, false);
    HogDetector ours(model, HogNumerics::kExact);
    std::vector<HogWindow> windows;
    ours.detect(frame, {}, windows);
    // OpenCV groups the windows in the order its levels finished; ours are
    // in level order, which is the order OpenCV's one-thread run has.
    groupWindows(windows, frame.size(), {HogGrouping::kOpenCv, 0.5, 2, 0.2});
    ASSERT_FALSE(expected.empty());
    EXPECT_EQ(testing::byBox(windows), testing::byBox(expected, expected_scores)) << model.parameters.window;
  }
  // NMS keeps the best of overlapping windows, and nothing outside the image.
  std::vector<HogWindow> w{{{0, 0, 10, 10}, 1.0, 1}, {{1, 0, 10, 10}, 2.0, 1}, {{-50, 0, 10, 10}, 3.0, 1}};
  groupWindows(w, {100, 100}, {HogGrouping::kNms, 0.5, 2, 0.2});
  ASSERT_EQ(w.size(), 1U);
  EXPECT_EQ(w[0].score, 2.0);
}

// Our row-by-row resize is the pyramid's: it must give cv::resize's
// INTER_LINEAR_EXACT bit for bit, at every level and at odd sizes.
TEST(LinearExactResize, EqualsOpenCvsOnEveryPyramidLevelAndOddSizes) {
  ASSERT_FALSE(petsFrames().empty()) << "cannot read " << kPetsVideo;
  const auto expectSame = [](const cv::Mat& image, cv::Size size) {
    cv::Mat theirs, ours;
    cv::resize(image, theirs, size, 0, 0, cv::INTER_LINEAR_EXACT);
    resizeLinearExact(image, ours, size);
    ASSERT_EQ(ours.size(), theirs.size());
    cv::Mat difference;
    cv::absdiff(ours, theirs, difference);
    EXPECT_EQ(cv::countNonZero(difference.reshape(1)), 0)
        << image.size() << " to " << size << ", " << image.channels() << " channels";
  };
  cv::Mat grey;
  cv::cvtColor(petsFrames()[1], grey, cv::COLOR_BGR2GRAY);
  int levels = 0;
  for (const cv::Mat& image : {petsFrames()[0], grey}) {
    for (double scale = 1.05; image.cols / scale >= 48; scale *= 1.05, ++levels) {
      expectSame(image,
                 {static_cast<int>(std::lrint(image.cols / scale)), static_cast<int>(std::lrint(image.rows / scale))});
    }
  }
  EXPECT_GT(levels, 50);
  cv::Mat noise(37, 23, CV_8UC3);
  cv::randu(noise, 0, 256);
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(23, 1), cv::Size(1, 37), cv::Size(46, 74), cv::Size(61, 19),
                              cv::Size(22, 36), cv::Size(5, 3)}) {
    expectSame(noise, size);
  }
  expectSame(cv::Mat(1, 1, CV_8UC1, cv::Scalar(200)), {9, 4});
}

TEST(HogDetector, AnyImageSizeIsHandled) {
  HogDetector hog(HogModel::openCvDefaultPeople());
  std::vector<HogWindow> windows;
  HogDetectOptions options;
  options.hit_threshold = -1e9;  // every window that exists is reported
  hog.detect(cv::Mat(), options, windows);
  EXPECT_TRUE(windows.empty());
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(63, 127), cv::Size(64, 127), cv::Size(3, 500)}) {
    hog.detect(cv::Mat(size, CV_8UC3, cv::Scalar(90, 120, 200)), options, windows);
    EXPECT_TRUE(windows.empty()) << size;
  }
  // Exactly one window's size: one window.
  hog.detect(cv::Mat(128, 64, CV_8UC1, cv::Scalar(7)), options, windows);
  EXPECT_EQ(windows.size(), 1U);
  // A window smaller than the image, with padding: windows overhang it.
  options.padding = {8, 8};
  hog.detect(cv::Mat(40, 30, CV_8UC1, cv::Scalar(7)), options, windows);
  EXPECT_TRUE(windows.empty());
  hog.detect(cv::Mat(120, 60, CV_8UC1, cv::Scalar(7)), options, windows);
  EXPECT_FALSE(windows.empty());
  // Other pixel types are refused, not misread.
  hog.detect(cv::Mat(200, 100, CV_16UC1, cv::Scalar(7)), options, windows);
  EXPECT_TRUE(windows.empty());
}

TEST(HogModel, SavedLoadedAndSavedAgainIsTheSameAndOpenCvReadsIt) {
  HogModel model = HogModel::openCvDaimlerPeople();
  model.calibration = PlattCalibration{-1.7, 0.3};
  const std::string text = serializeHogModel(model);
  const auto back = parseHogModel(text);
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_EQ(back->weights, model.weights);
  EXPECT_EQ(static_cast<float>(back->bias), static_cast<float>(model.bias));
  ASSERT_TRUE(back->calibration.has_value());
  EXPECT_EQ(back->calibration->a, -1.7);
  EXPECT_EQ(serializeHogModel(*back), text);
  // OpenCV loads our file and sees the same detector.
  const auto path = std::filesystem::temp_directory_path() / "usard-hog-model-test.yml";
  {
    cv::FileStorage fs(path.string(), cv::FileStorage::WRITE);
    fs.release();
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
  }
  cv::HOGDescriptor hog;
  ASSERT_TRUE(hog.load(path.string()));
  std::filesystem::remove(path);
  EXPECT_EQ(hog.winSize, cv::Size(48, 96));
  EXPECT_FALSE(hog.gammaCorrection) << "Daimler's detector runs without gamma, as in OpenCV's peopledetect";
  ASSERT_EQ(hog.svmDetector.size(), model.weights.size() + 1);
  EXPECT_EQ(hog.svmDetector[5], model.weights[5]);
  // And a file OpenCV saved loads here.
  cv::HOGDescriptor saved;
  saved.setSVMDetector(cv::HOGDescriptor::getDefaultPeopleDetector());
  cv::FileStorage out(".xml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  saved.write(out, "hog");
  const auto from_opencv = parseHogModel(out.releaseAndGetString());
  ASSERT_TRUE(from_opencv.has_value()) << from_opencv.error().message;
  EXPECT_EQ(from_opencv->weights, HogModel::openCvDefaultPeople().weights);
}

TEST(HogModel, BadFilesGiveAClearError) {
  const std::string good = serializeHogModel(HogModel::openCvDaimlerPeople());
  const auto expectError = [](const std::string& text, const std::string& words) {
    const auto m = parseHogModel(text);
    ASSERT_FALSE(m.has_value()) << "accepted: " << text.substr(0, 80);
    EXPECT_NE(m.error().message.find(words), std::string::npos) << m.error().message;
  };
  expectError("", "empty");
  expectError(good.substr(0, good.size() / 2), "");
  expectError("%YAML:1.0\n---\nhog: 3\n", "map");
  std::string wrong_window = good;
  wrong_window.replace(wrong_window.find("[ 48, 96 ]"), 10, "[ 64, 128 ]");
  expectError(wrong_window, "SVM coefficients");
  std::string nan = good;
  const auto at = nan.find("SVMDetector: [ ") + 15;
  nan.replace(at, nan.find(',', at) - at, ".nan");
  expectError(nan, "not a finite number");
  std::string bad_cell = good;
  bad_cell.replace(bad_cell.find("cellSize: [ 8, 8 ]"), 18, "cellSize: [ 7, 8 ]");
  expectError(bad_cell, "whole number of cells");
}

}  // namespace
}  // namespace usard::detection

namespace usard::detection {
namespace {

TEST(DetectionEvaluation, MotBoxesParseAndBadLinesAreNamed) {
  const auto ok = parseMotBoxes("1,9,499,158,31.03,75.17,1,-4.1,-7.3,0\n\n2,3,10,20,30,40,0\r\n");
  ASSERT_TRUE(ok.has_value()) << ok.error().message;
  ASSERT_EQ(ok->size(), 2U);
  EXPECT_EQ((*ok)[0].frame, 1);
  EXPECT_DOUBLE_EQ((*ok)[0].box.x, 498.0) << "1-based pixels become 0-based";
  EXPECT_DOUBLE_EQ((*ok)[1].conf, 0.0);
  const auto bad = parseMotBoxes("1,2,3,4,5,6\n1,2,x,4,5,6\n");
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message.find("line 2"), std::string::npos) << bad.error().message;
  EXPECT_FALSE(parseMotBoxes("1,2,3\n").has_value());
  EXPECT_FALSE(parseMotBoxes("0,2,3,4,5,6\n").has_value());
}

TEST(DetectionEvaluation, NmsAndTheVocApAreHandComputedCases) {
  std::vector<ScoredBox> boxes{{{0, 0, 10, 10}, 0.5}, {{1, 0, 10, 10}, 0.9}, {{50, 50, 10, 10}, 0.1}};
  greedyNms(boxes, 0.5);
  ASSERT_EQ(boxes.size(), 2U);
  EXPECT_EQ(boxes[0].score, 0.9);
  EXPECT_EQ(boxes[1].score, 0.1);
  // Two images, three people (one of them ignored in image 2).
  std::vector<ImageTruth> truth(2);
  truth[0].positives = {{0, 0, 10, 20}, {100, 0, 10, 20}};
  truth[1].positives = {{0, 0, 10, 20}};
  truth[1].ignored = {{200, 0, 10, 20}};
  std::vector<std::vector<ScoredBox>> dets(2);
  dets[0] = {{{0, 0, 10, 20}, 0.9}, {{300, 0, 10, 20}, 0.8}, {{0, 1, 10, 20}, 0.7}};
  dets[1] = {{{200, 0, 10, 20}, 0.95}, {{0, 0, 10, 20}, 0.6}};
  const PrecisionRecall r = evaluateDetections(dets, truth);
  // In score order: ignored (dropped), TP, FP, FP (box taken), TP.
  EXPECT_EQ(r.positives, 3U);
  EXPECT_EQ(r.detections, 4U);
  EXPECT_EQ(r.true_positives, 2U);
  EXPECT_DOUBLE_EQ(r.recall, 2.0 / 3.0);
  // Envelope: precision 1 up to recall 1/3, then 1/2 up to 2/3.
  EXPECT_NEAR(r.average_precision, 1.0 / 3.0 * 1.0 + 1.0 / 3.0 * 0.5, 1e-12);
  // Each detection's outcome, as the AP counted it.
  using Outcome = PrecisionRecall::Outcome;
  EXPECT_EQ(r.outcomes[0], (std::vector<Outcome>{Outcome::kHit, Outcome::kFalsePositive, Outcome::kFalsePositive}));
  EXPECT_EQ(r.outcomes[1], (std::vector<Outcome>{Outcome::kIgnored, Outcome::kHit}));
  // The ignore rule: conf 0, too short, or mostly outside the image.
  const ImageTruth t = truthForImage({{1, 1, {10, 10, 20, 80}, 1},
                                      {1, 2, {10, 10, 20, 80}, 0},
                                      {1, 3, {10, 10, 20, 40}, 1},
                                      {1, 4, {-15, 10, 20, 80}, 1}},
                                     {100, 100}, 64);
  EXPECT_EQ(t.positives.size(), 1U);
  EXPECT_EQ(t.ignored.size(), 3U);
  // peopledetect's shrink.
  const cv::Rect2d s = shrinkToPerson({100, 50, 64, 128});
  EXPECT_EQ(s, cv::Rect2d(106, 59, 51, 102));
}

}  // namespace
}  // namespace usard::detection
