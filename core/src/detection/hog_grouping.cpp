// Grouping raw HOG windows: greedy NMS, or OpenCV's own grouping (called,
// not rewritten, so that it stays OpenCV's).

#include <opencv2/objdetect.hpp>

#include <algorithm>

#include "usard/core/detection/evaluation.hpp"
#include "usard/core/detection/hog.hpp"

namespace usard::detection {

void groupWindows(std::vector<HogWindow>& windows, cv::Size image, const HogGroupingOptions& options) {
  const cv::Rect frame(0, 0, image.width, image.height);
  switch (options.mode) {
    case HogGrouping::kNone: break;
    case HogGrouping::kNms:
      greedyNmsBy(windows, options.nms_iou, [](const HogWindow& w) { return cv::Rect2d(w.box); });
      break;
    case HogGrouping::kOpenCv: {
      std::vector<cv::Rect> boxes;
      std::vector<double> scores;
      boxes.reserve(windows.size());
      scores.reserve(windows.size());
      for (const auto& w : windows) {
        boxes.push_back(w.box);
        scores.push_back(w.score);
      }
      static const cv::HOGDescriptor grouping;  // groupRectangles reads none of its parameters
      grouping.groupRectangles(boxes, scores, options.min_neighbours, options.eps);
      windows.clear();
      for (std::size_t i = 0; i < boxes.size(); ++i) windows.push_back({boxes[i], scores[i], 1.0});
      break;
    }
  }
  // detectMultiScale's clipObjects: clip, and drop what falls outside.
  std::size_t kept = 0;
  for (auto& w : windows) {
    const cv::Rect r = w.box & frame;
    if (r.area() <= 0) continue;
    w.box = r;
    windows[kept++] = w;
  }
  windows.resize(kept);
}

}  // namespace usard::detection
