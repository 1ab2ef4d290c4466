// Precision-recall curves as a PNG, for usar-eval detect and victims.

#include "plot.hpp"

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace usard::tools {

bool drawPrecisionRecall(const std::vector<Curve>& results, const std::string& path, const std::string& title) {
  const int w = 640, h = 520, left = 60, bottom = 60, top = 40, right = 20;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto px = [&](double recall, double precision) {
    return cv::Point(left + static_cast<int>(recall * (w - left - right)),
                     h - bottom - static_cast<int>(precision * (h - bottom - top)));
  };
  for (int i = 0; i <= 10; ++i) {
    const double v = i / 10.0;
    cv::line(img, px(v, 0), px(v, 1), cv::Scalar(230, 230, 230));
    cv::line(img, px(0, v), px(1, v), cv::Scalar(230, 230, 230));
    cv::putText(img, fmt::format("{:.1f}", v), px(v, 0) + cv::Point(-10, 20), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
    cv::putText(img, fmt::format("{:.1f}", v), px(0, v) + cv::Point(-35, 5), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0));
  }
  cv::rectangle(img, px(0, 1), px(1, 0), cv::Scalar(0, 0, 0));
  cv::putText(img, "recall", {w / 2 - 20, h - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  cv::putText(img, "precision", {5, top - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  cv::putText(img, title, {left + 80, top - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  const cv::Scalar colours[] = {{200, 60, 0}, {0, 120, 230}, {40, 160, 40}};
  for (std::size_t i = 0; i < results.size(); ++i) {
    const cv::Scalar c = colours[i % 3];
    const auto& curve = results[i].points;
    for (std::size_t k = 1; k < curve.size(); ++k) {
      cv::line(img, px(curve[k - 1].x, curve[k - 1].y), px(curve[k].x, curve[k].y), c, 2, cv::LINE_AA);
    }
    cv::putText(img,
                fmt::format("{}: AP {:.3f}, recall {:.3f}", results[i].name, results[i].average_precision,
                            results[i].max_recall),
                {left + 20, h - bottom - 20 - 22 * static_cast<int>(results.size() - 1 - i)}, cv::FONT_HERSHEY_SIMPLEX,
                0.5, c, 1, cv::LINE_AA);
  }
  try {
    return cv::imwrite(path, img);
  } catch (const cv::Exception&) {
    return false;  // an unknown extension
  }
}

}  // namespace usard::tools
