#pragma once

#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace usard::tools {

/// One precision-recall curve: (recall, precision) points by falling score.
struct Curve {
  std::string name;
  std::vector<cv::Point2d> points;
  double average_precision{0.0};
  double max_recall{0.0};
};

/// Draws the curves into a PNG at `path`; false when it could not be written.
bool drawPrecisionRecall(const std::vector<Curve>& results, const std::string& path, const std::string& title);

}  // namespace usard::tools
