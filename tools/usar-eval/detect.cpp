// usar-eval detect: single-frame detection AP on a video with MOTChallenge
// ground truth, for OpenCV's HOG, for ours, or for detections from a file;
// and the window-level parity of ours with OpenCV's.

#include "detect.hpp"

#include "exit_codes.hpp"

#include "plot.hpp"

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "usard/core/detection/evaluation.hpp"
#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/hog_opencv.hpp"
#include "usard/daemon/task_pool.hpp"
#include "usard/tools/progress_bar.hpp"
#include "usard/tools/read_file.hpp"

namespace usard::tools {
namespace {

using detection::HogModel;
using detection::ScoredBox;

struct Engine {
  std::string name;
  std::vector<std::vector<ScoredBox>> per_frame;  ///< after NMS, shrunk and clipped
};

/// Raw windows to the protocol's detections: greedy NMS at IoU 0.5 on the
/// windows, then each shrunk to the person and clipped to the image.
std::vector<ScoredBox> toDetections(std::vector<ScoredBox> windows, cv::Size image) {
  detection::greedyNms(windows, 0.5);
  const cv::Rect2d frame(0, 0, image.width, image.height);
  for (auto& w : windows) {
    const cv::Rect r(static_cast<int>(w.box.x), static_cast<int>(w.box.y), static_cast<int>(w.box.width),
                     static_cast<int>(w.box.height));
    w.box = detection::shrinkToPerson(r) & frame;
  }
  return windows;
}

}  // namespace

int runDetect(const DetectArgs& args) {
  const bool daimler = args.detector == "daimler";
  if (!daimler && args.detector != "default") {
    std::cerr << "usar-eval detect: --detector is default or daimler\n";
    return kExitUsage;
  }
  const auto gt_text = readWholeFile(args.ground_truth);
  if (!gt_text) {
    std::cerr << "usar-eval detect: cannot read " << args.ground_truth << '\n';
    return kExitNoInput;
  }
  auto gt = detection::parseMotBoxes(*gt_text);
  if (!gt) {
    std::cerr << "usar-eval detect: " << args.ground_truth << ": " << gt.error().message << '\n';
    return kExitDataError;
  }
  std::map<int, std::vector<detection::MotBox>> gt_by_frame;
  for (const auto& b : *gt) gt_by_frame[b.frame].push_back(b);
  std::map<int, std::vector<ScoredBox>> file_detections;
  if (!args.detections.empty()) {
    const auto text = readWholeFile(args.detections);
    if (!text) {
      std::cerr << "usar-eval detect: cannot read " << args.detections << '\n';
      return kExitNoInput;
    }
    auto dets = detection::parseMotBoxes(*text);
    if (!dets) {
      std::cerr << "usar-eval detect: " << args.detections << ": " << dets.error().message << '\n';
      return kExitDataError;
    }
    for (const auto& d : *dets) file_detections[d.frame].push_back({d.box, d.conf});
  }

  cv::VideoCapture video(args.video);
  if (!video.isOpened()) {
    std::cerr << "usar-eval detect: cannot open " << args.video << '\n';
    return kExitNoInput;
  }
  const auto total = static_cast<std::size_t>(std::max(0.0, video.get(cv::CAP_PROP_FRAME_COUNT)));
  const std::size_t frames = args.frames > 0 ? std::min<std::size_t>(args.frames, total) : total;
  const HogModel model = daimler ? HogModel::openCvDaimlerPeople() : HogModel::openCvDefaultPeople();
  const double min_height = daimler ? 48.0 : 64.0;
  cv::HOGDescriptor opencv = detection::toOpenCvDescriptor(model);
  detection::HogDetector ours(model);
  daemon::TaskPool pool(args.threads);
  detection::HogDetectOptions options;
  options.hit_threshold = args.hit_threshold;

  const bool run_opencv = args.engines.count("opencv") != 0, run_usard = args.engines.count("usard") != 0;
  Engine e_opencv{"OpenCV " + std::string(CV_VERSION), {}}, e_usard{"usard", {}}, e_file{args.detections, {}};
  std::vector<detection::ImageTruth> truth;
  std::size_t windows_opencv = 0, windows_matched = 0, frames_all_matched = 0;
  double worst_frame_share = 1.0, worst_score_difference = 0.0;
  int worst_frame = 0;
  ProgressBar bar(frames, "frames");
  cv::Mat frame;
  std::vector<cv::Rect> cv_boxes;
  std::vector<double> cv_scores;
  std::vector<detection::HogWindow> windows;
  for (std::size_t i = 0; i < frames && video.read(frame); ++i) {
    const int number = static_cast<int>(i) + 1;  // MOTChallenge frames start at 1
    const cv::Rect image_rect(0, 0, frame.cols, frame.rows);
    truth.push_back(detection::truthForImage(gt_by_frame[number], frame.size(), min_height));
    std::vector<ScoredBox> raw_opencv, raw_usard;
    if (run_opencv) {
      // One thread: OpenCV 4.6's detectMultiScale on two threads gave other
      // windows in two runs of the same video (AP 0.7427 and 0.7421 with
      // the Daimler detector); on one it is repeatable.
      cv::setNumThreads(1);
      opencv.detectMultiScale(frame, cv_boxes, cv_scores, args.hit_threshold, cv::Size(8, 8), cv::Size(0, 0), 1.05, 0.0,
                              false);
      for (std::size_t k = 0; k < cv_boxes.size(); ++k) raw_opencv.push_back({cv::Rect2d(cv_boxes[k]), cv_scores[k]});
      e_opencv.per_frame.push_back(toDetections(raw_opencv, frame.size()));
    }
    if (run_usard) {
      // Our threads are the pool's: OpenCV's own pool (inside cv::resize and
      // cv::cartToPolar) stays out of their way.
      cv::setNumThreads(1);
      ours.detect(frame, options, windows, &pool);
      for (const auto& w : windows) {
        const cv::Rect r = w.box & image_rect;  // OpenCV clips its raw windows too
        if (r.area() > 0) raw_usard.push_back({cv::Rect2d(r), w.score});
      }
      e_usard.per_frame.push_back(toDetections(raw_usard, frame.size()));
    }
    if (run_opencv && run_usard) {
      // Window-level parity: each of OpenCV's raw windows must have one of
      // ours at IoU >= 0.9 with a score within 1e-3.
      std::size_t matched = 0;
      for (const auto& c : raw_opencv) {
        bool found = false;
        for (const auto& u : raw_usard) {
          if (detection::intersectionOverUnion(c.box, u.box) >= 0.9 && std::fabs(c.score - u.score) <= 1e-3) {
            found = true;
            break;
          }
        }
        double nearest = 1e9;
        for (const auto& u : raw_usard) {
          if (detection::intersectionOverUnion(c.box, u.box) >= 0.9)
            nearest = std::min(nearest, std::fabs(c.score - u.score));
        }
        if (nearest < 1e9) worst_score_difference = std::max(worst_score_difference, nearest);
        matched += found ? 1 : 0;
      }
      windows_opencv += raw_opencv.size();
      windows_matched += matched;
      const double share =
          raw_opencv.empty() ? 1.0 : static_cast<double>(matched) / static_cast<double>(raw_opencv.size());
      if (share >= 1.0) ++frames_all_matched;
      if (share < worst_frame_share) {
        worst_frame_share = share;
        worst_frame = number;
      }
    }
    if (!file_detections.empty()) e_file.per_frame.push_back(toDetections(file_detections[number], frame.size()));
    bar.update(i + 1);
  }
  std::vector<std::pair<std::string, detection::PrecisionRecall>> results;
  for (const Engine* e : {&e_opencv, &e_usard, &e_file}) {
    if (e->per_frame.empty()) continue;
    results.emplace_back(e->name, detection::evaluateDetections(e->per_frame, truth));
  }
  std::cout << fmt::format(
      "{} frames of {}, {} detector ({}x{}), hit threshold {}, ground-truth boxes {} px and taller\n", truth.size(),
      args.video, args.detector, model.parameters.window.width, model.parameters.window.height, args.hit_threshold,
      min_height);
  for (const auto& [name, r] : results) {
    std::cout << fmt::format("{:<14} AP {:.4f}  recall {:.4f}  ({} of {} boxes found, {} detections)\n", name,
                             r.average_precision, r.recall, r.true_positives, r.positives, r.detections);
  }
  if (run_opencv && run_usard) {
    std::cout << fmt::format(
        "parity: {} of {} OpenCV raw windows ({:.3f}%) matched by ours at IoU >= 0.9 and |score difference| <= 1e-3; "
        "{} of {} frames fully; worst frame {} at {:.3f}%; largest score difference {:.3g} (IoU >= 0.9)\n",
        windows_matched, windows_opencv,
        windows_opencv > 0 ? 100.0 * static_cast<double>(windows_matched) / static_cast<double>(windows_opencv) : 100.0,
        frames_all_matched, truth.size(), worst_frame, 100.0 * worst_frame_share, worst_score_difference);
    if (results.size() >= 2) {
      std::cout << fmt::format("AP difference (ours - OpenCV): {:+.4f} points\n",
                               100.0 * (results[1].second.average_precision - results[0].second.average_precision));
    }
  }
  if (!args.plot.empty()) {
    std::vector<Curve> curves;
    for (const auto& [name, pr] : results) curves.push_back({name, pr.curve, pr.average_precision, pr.recall});
    if (!drawPrecisionRecall(curves, args.plot, fmt::format("PETS S2.L1, {} detector", args.detector))) {
      std::cerr << "usar-eval detect: cannot write " << args.plot << '\n';
      return kExitIo;
    }
    std::cout << "wrote " << args.plot << '\n';
  }
  return 0;
}

}  // namespace usard::tools
