#include "usard/core/detection/evaluation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <numeric>

namespace usard::detection {

Expected<std::vector<MotBox>> parseMotBoxes(std::string_view text) {
  std::vector<MotBox> out;
  std::size_t line_number = 0;
  while (!text.empty()) {
    const std::size_t end = std::min(text.find('\n'), text.size());
    std::string_view line = text.substr(0, end);
    text.remove_prefix(std::min(end + 1, text.size()));
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.find_first_not_of(" \t") == std::string_view::npos) continue;
    double f[7] = {0, 0, 0, 0, 0, 0, 1};
    int count = 0;
    std::string_view rest = line;
    while (count < 7 && !rest.empty()) {
      const std::size_t comma = std::min(rest.find(','), rest.size());
      std::string_view field = rest.substr(0, comma);
      while (!field.empty() && field.front() == ' ') field.remove_prefix(1);
      while (!field.empty() && field.back() == ' ') field.remove_suffix(1);
      const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), f[count]);
      if (ec != std::errc() || ptr != field.data() + field.size() || !std::isfinite(f[count])) {
        return fail(Error::protocol(fmt::format("line {}: field {} is not a number", line_number, count + 1)));
      }
      ++count;
      rest.remove_prefix(std::min(comma + 1, rest.size()));
    }
    if (count < 6) {
      return fail(Error::protocol(
          fmt::format("line {}: {} fields; expected frame,id,left,top,width,height[,conf,...]", line_number, count)));
    }
    if (f[0] < 1 || f[4] < 0 || f[5] < 0) {
      return fail(Error::protocol(fmt::format("line {}: a frame below 1 or a negative size", line_number)));
    }
    out.push_back({static_cast<int>(f[0]), static_cast<int>(f[1]), {f[2] - 1.0, f[3] - 1.0, f[4], f[5]}, f[6]});
  }
  return out;
}

double intersectionOverUnion(const cv::Rect2d& a, const cv::Rect2d& b) noexcept {
  const double inter = (a & b).area();
  const double uni = a.area() + b.area() - inter;
  return uni > 0.0 ? inter / uni : 0.0;
}

cv::Rect2d shrinkToPerson(const cv::Rect& w) noexcept {
  // As peopledetect.cpp: the window has a margin around the person.
  cv::Rect r = w;
  r.x += cvRound(r.width * 0.1);
  r.width = cvRound(r.width * 0.8);
  r.y += cvRound(r.height * 0.07);
  r.height = cvRound(r.height * 0.8);
  return {static_cast<double>(r.x), static_cast<double>(r.y), static_cast<double>(r.width),
          static_cast<double>(r.height)};
}

ImageTruth truthForImage(const std::vector<MotBox>& boxes, cv::Size image, double min_height) {
  ImageTruth t;
  const cv::Rect2d frame(0, 0, image.width, image.height);
  for (const MotBox& b : boxes) {
    const double inside = b.box.area() > 0.0 ? (b.box & frame).area() / b.box.area() : 0.0;
    const bool ignore = b.conf == 0.0 || b.box.height < min_height || inside < 0.5;
    (ignore ? t.ignored : t.positives).push_back(b.box & frame);
  }
  return t;
}

PrecisionRecall evaluateDetections(const std::vector<std::vector<ScoredBox>>& detections,
                                   const std::vector<ImageTruth>& truth, double iou) {
  PrecisionRecall out;
  struct Ref {
    std::size_t image;
    std::size_t index;
    double score;
  };
  std::vector<Ref> all;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    for (std::size_t k = 0; k < detections[i].size(); ++k) all.push_back({i, k, detections[i][k].score});
  }
  std::stable_sort(all.begin(), all.end(), [](const Ref& a, const Ref& b) { return a.score > b.score; });
  out.outcomes.resize(detections.size());
  for (std::size_t i = 0; i < detections.size(); ++i) {
    out.outcomes[i].assign(detections[i].size(), PrecisionRecall::Outcome::kFalsePositive);
  }
  std::vector<std::vector<bool>> matched(truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i) {
    matched[i].assign(truth[i].positives.size(), false);
    out.positives += truth[i].positives.size();
  }
  std::size_t tp = 0, fp = 0;
  for (const Ref& r : all) {
    const cv::Rect2d& d = detections[r.image][r.index].box;
    double best = 0.0;
    int best_positive = -1;
    bool best_ignored = false;
    if (r.image < truth.size()) {
      const ImageTruth& t = truth[r.image];
      for (std::size_t k = 0; k < t.positives.size(); ++k) {
        const double o = intersectionOverUnion(d, t.positives[k]);
        if (o > best) {
          best = o;
          best_positive = static_cast<int>(k);
          best_ignored = false;
        }
      }
      for (const auto& g : t.ignored) {
        const double o = intersectionOverUnion(d, g);
        if (o > best) {
          best = o;
          best_positive = -1;
          best_ignored = true;
        }
      }
    }
    if (best >= iou && best_ignored) {  // on a box that does not count
      out.outcomes[r.image][r.index] = PrecisionRecall::Outcome::kIgnored;
      continue;
    }
    if (best >= iou && best_positive >= 0 && !matched[r.image][static_cast<std::size_t>(best_positive)]) {
      matched[r.image][static_cast<std::size_t>(best_positive)] = true;
      out.outcomes[r.image][r.index] = PrecisionRecall::Outcome::kHit;
      ++tp;
    } else {
      ++fp;
    }
    out.curve.push_back({out.positives > 0 ? static_cast<double>(tp) / static_cast<double>(out.positives) : 0.0,
                         static_cast<double>(tp) / static_cast<double>(tp + fp)});
  }
  out.detections = tp + fp;
  out.true_positives = tp;
  out.recall = out.positives > 0 ? static_cast<double>(tp) / static_cast<double>(out.positives) : 0.0;
  // All-point AP (VOC 2010 on): the area under the precision envelope.
  std::vector<double> recall{0.0}, precision{0.0};
  for (const auto& p : out.curve) {
    recall.push_back(p.x);
    precision.push_back(p.y);
  }
  recall.push_back(recall.back());
  precision.push_back(0.0);
  for (std::size_t i = precision.size() - 1; i-- > 0;) precision[i] = std::max(precision[i], precision[i + 1]);
  for (std::size_t i = 1; i < recall.size(); ++i) out.average_precision += (recall[i] - recall[i - 1]) * precision[i];
  return out;
}

}  // namespace usard::detection
