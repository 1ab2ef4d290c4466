// Shared by the HOG tests: real PETS 2009 frames, and raw windows compared
// by their box.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "usard/core/detection/hog.hpp"
#include "usard/testing/files.hpp"

namespace usard::detection::testing {

inline const std::string kPetsVideo = usard::testing::sourcePath("../shared/data/pets09-s2l1/vtest.avi").string();

/// Every `spacing`-th frame of the PETS video (768x576 BGR), at most `count`.
inline std::vector<cv::Mat> petsFrames(int count, int spacing) {
  std::vector<cv::Mat> out;
  cv::VideoCapture video(kPetsVideo);
  cv::Mat frame;
  for (int i = 0; static_cast<int>(out.size()) < count && video.read(frame); ++i) {
    if (i % spacing == 0) out.push_back(frame.clone());
  }
  return out;
}

using BoxKey = std::tuple<int, int, int, int>;
using WindowScores = std::map<BoxKey, double>;

/// Windows by box; with `clip_to`, clipped to it as cv::HOGDescriptor's
/// output is, and dropped where nothing is left.
inline WindowScores byBox(const std::vector<HogWindow>& windows, const cv::Rect* clip_to = nullptr) {
  WindowScores out;
  for (const auto& w : windows) {
    const cv::Rect b = clip_to != nullptr ? (w.box & *clip_to) : w.box;
    if (b.area() > 0) out[{b.x, b.y, b.width, b.height}] = w.score;
  }
  return out;
}

/// cv::HOGDescriptor's output by box.
inline WindowScores byBox(const std::vector<cv::Rect>& boxes, const std::vector<double>& scores) {
  WindowScores out;
  for (std::size_t i = 0; i < boxes.size() && i < scores.size(); ++i) {
    out[{boxes[i].x, boxes[i].y, boxes[i].width, boxes[i].height}] = scores[i];
  }
  return out;
}

struct WindowMatch {
  std::size_t matched{0};  ///< expected windows found with the same box
  double worst{0.0};       ///< the largest score difference among them
};

inline WindowMatch matchWindows(const WindowScores& expected, const WindowScores& actual) {
  WindowMatch m;
  for (const auto& [box, score] : expected) {
    const auto it = actual.find(box);
    if (it == actual.end()) continue;
    ++m.matched;
    m.worst = std::max(m.worst, std::fabs(it->second - score));
  }
  return m;
}

}  // namespace usard::detection::testing
