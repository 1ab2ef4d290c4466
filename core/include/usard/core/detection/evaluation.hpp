#pragma once

#include <opencv2/core/types.hpp>

#include <algorithm>
#include <cstdint>
#include <string_view>
#include <vector>

#include "usard/core/error.hpp"

namespace usard::detection {

/// One MOTChallenge ground-truth row: frame,id,left,top,width,height,conf,...
/// with the box converted from 1-based to 0-based pixels.
struct MotBox {
  int frame{0};
  int id{0};
  cv::Rect2d box;
  double conf{1.0};
};

/// Parses gt.txt (or det.txt); a malformed line is an error naming it.
[[nodiscard]] Expected<std::vector<MotBox>> parseMotBoxes(std::string_view text);

struct ScoredBox {
  cv::Rect2d box;
  double score{0.0};
};

[[nodiscard]] double intersectionOverUnion(const cv::Rect2d& a, const cv::Rect2d& b) noexcept;

/// Greedy non-maximum suppression: highest score first, dropping every item
/// whose box overlaps a kept one's by more than `iou`. Keeps the survivors
/// sorted by score, highest first. `box(item)` gives a cv::Rect2d.
template <typename T, typename BoxOf>
void greedyNmsBy(std::vector<T>& items, double iou, BoxOf box) {
  std::stable_sort(items.begin(), items.end(), [](const T& x, const T& y) { return x.score > y.score; });
  std::size_t kept = 0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    bool suppressed = false;
    for (std::size_t k = 0; k < kept && !suppressed; ++k) {
      suppressed = intersectionOverUnion(box(items[k]), box(items[i])) > iou;
    }
    if (!suppressed) items[kept++] = items[i];
  }
  items.resize(kept);
}

inline void greedyNms(std::vector<ScoredBox>& boxes, double iou) {
  greedyNmsBy(boxes, iou, [](const ScoredBox& b) { return b.box; });
}

/// OpenCV's peopledetect sample shrinks a HOG window to the person in it.
[[nodiscard]] cv::Rect2d shrinkToPerson(const cv::Rect& window) noexcept;

/// Ground truth of one image: boxes to find, and boxes to ignore (neither a
/// hit nor a false positive).
struct ImageTruth {
  std::vector<cv::Rect2d> positives;
  std::vector<cv::Rect2d> ignored;
};

/// The detection protocol's ignore rule: conf 0, shorter than min_height, or
/// less than half inside the image.
[[nodiscard]] ImageTruth truthForImage(const std::vector<MotBox>& boxes, cv::Size image, double min_height);

struct PrecisionRecall {
  double average_precision{0.0};  ///< PASCAL VOC all-point AP
  double recall{0.0};             ///< at the lowest score
  std::size_t positives{0};
  std::size_t detections{0};  ///< counted ones (not on ignored boxes)
  std::size_t true_positives{0};
  std::vector<cv::Point2d> curve;  ///< (recall, precision), by falling score
  /// Per image, per detection: a hit, a false positive, or dropped (on an
  /// ignored box). What a score calibration is fitted to.
  enum class Outcome : std::uint8_t { kFalsePositive, kHit, kIgnored };
  std::vector<std::vector<Outcome>> outcomes;
};

/// VOC devkit matching over all images: detections in score order each take
/// the box of highest IoU; a box is matched once; a detection whose best
/// box is ignored is dropped; IoU under `iou` or an already matched box is a
/// false positive.
[[nodiscard]] PrecisionRecall evaluateDetections(const std::vector<std::vector<ScoredBox>>& detections,
                                                 const std::vector<ImageTruth>& truth, double iou = 0.5);

}  // namespace usard::detection
