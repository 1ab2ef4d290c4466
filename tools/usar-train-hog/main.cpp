// usar-train-hog: trains a linear-SVM HOG detector (cv::ml::SVM) from
// annotated frames: a MOTChallenge video with gt.txt, or a usar-sim render
// folder (annotations.jsonl). Positives are the annotated people, mirrored
// too; negatives are random windows clear of them, then hard negatives
// mined over several rounds with the detector itself. The last share of the
// frames is held out: Platt's a and b are fitted there, on the post-NMS
// detections, and the training and validation AP are reported with the
// usar-eval detect protocol. Writes an OpenCV-compatible model file with the
// calibration beside the weights.
//   usar-train-hog --video vtest.avi --gt gt.txt --out person.yml
//   usar-train-hog --sim render-dir --out victim.yml

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "usard/core/detection/evaluation.hpp"
#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/platt.hpp"
#include "usard/daemon/task_pool.hpp"
#include "usard/tools/progress_bar.hpp"
#include "usard/tools/read_file.hpp"

namespace {

using usard::detection::HogDetector;
using usard::detection::HogModel;
using usard::detection::ImageTruth;
using usard::detection::ScoredBox;

constexpr int kExitUsage = 64;
constexpr int kExitDataError = 65;
constexpr int kExitNoInput = 66;
constexpr int kExitIo = 74;
/// Windows scoring above this enter the AP and the Platt fit: low enough that
/// the precision-recall curve runs to its end.
constexpr double kEvaluationThreshold = -1.0;
/// Hard negatives are the windows inside the SVM's margin (f > -1), the ones
/// the hinge loss still counts.
constexpr double kMarginThreshold = -1.0;

struct Options {
  std::string video, gt, sim, out;
  std::string base{"default"};  ///< window geometry: default (64x128) or daimler (48x96)
  int frame_step{5};            ///< every n-th frame
  int max_frames{0};            ///< 0: all
  double validation_share{0.3};
  int negatives_per_frame{10};
  int rounds{2};  ///< hard-negative rounds after the first training
  int hard_negatives_per_round{4000};
  double c{0.01};
  int threads{2};
  unsigned seed{1};
};

/// One annotated frame, loaded when needed.
struct Sample {
  std::string image_path;  ///< empty: frame `video_index` of the video
  int video_index{-1};
  ImageTruth truth;
};

/// The window whose person box (OpenCV's peopledetect shrink) is `person`.
cv::Rect2d windowAround(const cv::Rect2d& person) {
  const double w = person.width / 0.8, h = person.height / 0.8;
  return {person.x - 0.1 * w, person.y - 0.07 * h, w, h};
}

/// The region of `image` under `box` (replicated past the borders), resized
/// to the window.
cv::Mat windowCrop(const cv::Mat& image, const cv::Rect2d& box, cv::Size window) {
  const cv::Rect r(static_cast<int>(std::lround(box.x)), static_cast<int>(std::lround(box.y)),
                   std::max(1, static_cast<int>(std::lround(box.width))),
                   std::max(1, static_cast<int>(std::lround(box.height))));
  const int left = std::max(0, -r.x), top = std::max(0, -r.y);
  const int right = std::max(0, r.x + r.width - image.cols), bottom = std::max(0, r.y + r.height - image.rows);
  cv::Mat padded;
  cv::copyMakeBorder(image, padded, top, bottom, left, right, cv::BORDER_REPLICATE);
  cv::Mat crop = padded(cv::Rect(r.x + left, r.y + top, r.width, r.height));
  cv::Mat out;
  cv::resize(crop, out, window, 0, 0, cv::INTER_AREA);
  return out;
}

bool overlapsAny(const cv::Rect2d& box, const ImageTruth& truth, double iou) {
  for (const auto* list : {&truth.positives, &truth.ignored}) {
    for (const auto& t : *list) {
      if (usard::detection::intersectionOverUnion(box, t) >= iou) return true;
      // A window holding most of a person is not a negative either.
      const double inside = (box & t).area();
      if (t.area() > 0 && inside / t.area() > 0.5) return true;
    }
  }
  return false;
}

class FrameSource {
 public:
  explicit FrameSource(const Options& o) : video_path_(o.video) {}
  cv::Mat load(const Sample& s) {
    if (!s.image_path.empty()) return cv::imread(s.image_path, cv::IMREAD_COLOR);
    if (!video_.isOpened()) video_.open(video_path_);
    if (next_ != s.video_index) {
      video_.set(cv::CAP_PROP_POS_FRAMES, s.video_index);
      next_ = s.video_index;
    }
    cv::Mat frame;
    if (video_.read(frame)) ++next_;
    return frame;
  }

 private:
  std::string video_path_;
  cv::VideoCapture video_;
  int next_{0};
};

/// Frames and truth from a MOTChallenge video.
std::optional<std::vector<Sample>> motSamples(const Options& o, double min_height) {
  const auto text = usard::tools::readWholeFile(o.gt);
  if (!text) {
    std::cerr << "usar-train-hog: cannot read " << o.gt << "\n";
    return std::nullopt;
  }
  auto boxes = usard::detection::parseMotBoxes(*text);
  if (!boxes) {
    std::cerr << "usar-train-hog: " << o.gt << ": " << boxes.error().message << "\n";
    return std::nullopt;
  }
  if (!std::filesystem::is_regular_file(o.video)) {
    std::cerr << "usar-train-hog: " << o.video << ": no such file\n";
    return std::nullopt;
  }
  cv::VideoCapture video(o.video);
  if (!video.isOpened()) {
    std::cerr << "usar-train-hog: cannot open " << o.video << "\n";
    return std::nullopt;
  }
  const cv::Size size(static_cast<int>(video.get(cv::CAP_PROP_FRAME_WIDTH)),
                      static_cast<int>(video.get(cv::CAP_PROP_FRAME_HEIGHT)));
  const int frames = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
  std::map<int, std::vector<usard::detection::MotBox>> by_frame;
  for (const auto& b : *boxes) by_frame[b.frame].push_back(b);
  std::vector<Sample> out;
  for (int i = 0; i < frames; i += std::max(1, o.frame_step)) {
    Sample s;
    s.video_index = i;
    s.truth = usard::detection::truthForImage(by_frame[i + 1], size, min_height);  // gt.txt counts from 1
    out.push_back(std::move(s));
  }
  return out;
}

/// Frames and truth from a usar-sim render folder: standing victims are the
/// positives; other victims are ignored; decoys are left as negatives.
std::optional<std::vector<Sample>> simSamples(const Options& o, double min_height) {
  namespace fs = std::filesystem;
  std::ifstream in(fs::path(o.sim) / "annotations.jsonl");
  if (!in) {
    std::cerr << "usar-train-hog: no annotations.jsonl in " << o.sim << " (run usar-sim render first)\n";
    return std::nullopt;
  }
  std::vector<Sample> out;
  std::string line;
  int index = 0, bad = 0;
  while (std::getline(in, line)) {
    const auto a = nlohmann::json::parse(line, nullptr, false);
    if (a.is_discarded() || !a.is_object() || !a.contains("visual") || !a["visual"].is_string()) {
      ++bad;
      continue;
    }
    if (index++ % std::max(1, o.frame_step) != 0) continue;
    Sample s;
    s.image_path = (fs::path(o.sim) / a["visual"].get<std::string>()).string();
    for (const auto& v : a.value("visual_objects", nlohmann::json::array())) {
      if (!v.contains("box_full") || !v["box_full"].is_array() || v["box_full"].size() != 4) continue;
      const auto& f = v["box_full"];
      const cv::Rect2d box(f[0].get<double>(), f[1].get<double>(), f[2].get<double>(), f[3].get<double>());
      if (v.value("kind", "") != "victim") continue;
      const bool standing = v.value("class", "") == "standing";
      const bool visible = !v["box_visible"].is_null() && v.value("visibility", 0.0) >= 0.7;
      (standing && visible && box.height >= min_height ? s.truth.positives : s.truth.ignored).push_back(box);
    }
    out.push_back(std::move(s));
  }
  if (bad > 0) std::cerr << fmt::format("usar-train-hog: {} unreadable annotation lines skipped\n", bad);
  return out;
}

/// One window's descriptor (the image is exactly the window).
std::vector<float> describe(HogDetector& hog, const cv::Mat& window_image) {
  std::vector<float> d;
  hog.compute(window_image, {8, 8}, {0, 0}, d);
  return d;
}

/// Descriptors and labels, grown over the rounds.
struct TrainingSet {
  cv::Mat samples;  ///< CV_32F, one descriptor per row
  std::vector<int> labels;
  void add(const std::vector<float>& d, int label) {
    samples.push_back(cv::Mat(1, static_cast<int>(d.size()), CV_32F, const_cast<float*>(d.data())).clone());
    labels.push_back(label);
  }
};

/// A linear SVM on the set; its primal weights and bias, signed so that
/// people score higher.
std::optional<HogModel> trainSvm(const TrainingSet& set, const HogModel& base, double c) {
  auto svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cv::ml::SVM::LINEAR);
  svm->setC(c);
  svm->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 20000, 1e-6));
  const cv::Mat labels(static_cast<int>(set.labels.size()), 1, CV_32S, const_cast<int*>(set.labels.data()));
  if (!svm->train(set.samples, cv::ml::ROW_SAMPLE, labels)) return std::nullopt;
  const cv::Mat sv = svm->getSupportVectors();  // one row: a linear SVM's compressed weights
  cv::Mat alpha, index;
  const double rho = svm->getDecisionFunction(0, alpha, index);
  HogModel m = base;
  m.calibration.reset();
  m.weights.assign(sv.ptr<float>(0), sv.ptr<float>(0) + sv.cols);
  m.bias = -rho;
  // OpenCV's sign convention depends on the label order: fix it by the data.
  double positive = 0, negative = 0;
  int np = 0, nn = 0;
  for (int r = 0; r < set.samples.rows; ++r) {
    const double f = set.samples.row(r).dot(cv::Mat(sv.row(0))) + m.bias;
    if (set.labels[static_cast<std::size_t>(r)] > 0) {
      positive += f;
      ++np;
    } else {
      negative += f;
      ++nn;
    }
  }
  if (np > 0 && nn > 0 && positive / np < negative / nn) {
    for (float& w : m.weights) w = -w;
    m.bias = -m.bias;
  }
  return m;
}

/// Post-NMS detections of a frame, shrunk to the person, with the raw
/// windows kept for mining.
std::vector<ScoredBox> detectFrame(HogDetector& hog, const cv::Mat& frame, usard::daemon::TaskPool& pool,
                                   double hit_threshold, std::vector<usard::detection::HogWindow>& raw) {
  usard::detection::HogDetectOptions options;
  options.hit_threshold = hit_threshold;
  hog.detect(frame, options, raw, &pool);
  std::vector<ScoredBox> boxes;
  for (const auto& w : raw) boxes.push_back({cv::Rect2d(w.box), w.score});
  usard::detection::greedyNms(boxes, 0.5);
  const cv::Rect2d image(0, 0, frame.cols, frame.rows);
  for (auto& b : boxes) b.box = usard::detection::shrinkToPerson(cv::Rect(b.box)) & image;
  return boxes;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"usar-train-hog: train a HOG+SVM detector with hard negatives and Platt calibration"};
  app.add_option("--video", o.video, "a video with MOTChallenge ground truth (--gt)");
  app.add_option("--gt", o.gt, "MOTChallenge gt.txt for --video");
  app.add_option("--sim", o.sim, "a usar-sim render folder (annotations.jsonl, visual/)");
  app.add_option("--out", o.out, "the model file to write (cv::HOGDescriptor YAML)")->required();
  app.add_option("--window", o.base, "window geometry: default (64x128) or daimler (48x96)")
      ->check(CLI::IsMember({"default", "daimler"}));
  app.add_option("--frame-step", o.frame_step, "use every n-th frame")->check(CLI::Range(1, 1000));
  app.add_option("--max-frames", o.max_frames, "at most this many frames (0: all)")->check(CLI::Range(0, 1000000));
  app.add_option("--validation-share", o.validation_share, "share of the frames, at the end, held out")
      ->check(CLI::Range(0.05, 0.9));
  app.add_option("--negatives-per-frame", o.negatives_per_frame, "random negative windows per training frame")
      ->check(CLI::Range(0, 1000));
  app.add_option("--rounds", o.rounds, "hard-negative mining rounds")->check(CLI::Range(0, 10));
  app.add_option("--hard-negatives", o.hard_negatives_per_round, "at most this many hard negatives per round")
      ->check(CLI::Range(0, 1000000));
  app.add_option("-C,--svm-c", o.c, "the SVM's C")->check(CLI::PositiveNumber);
  app.add_option("--threads", o.threads, "detector threads")->check(CLI::Range(1, 64));
  app.add_option("--seed", o.seed, "seed of the random negatives");
  CLI11_PARSE(app, argc, argv);
  if (o.sim.empty() == o.video.empty() || (!o.video.empty() && o.gt.empty())) {
    std::cerr << "usar-train-hog: give either --video with --gt, or --sim\n";
    return kExitUsage;
  }
  const HogModel base = o.base == "daimler" ? HogModel::openCvDaimlerPeople() : HogModel::openCvDefaultPeople();
  const cv::Size window = base.parameters.window;
  const double min_height = window.height * 0.8;  // the person in a window at scale 1
  auto samples = o.video.empty() ? simSamples(o, min_height) : motSamples(o, min_height);
  if (!samples) return kExitNoInput;
  if (o.max_frames > 0 && samples->size() > static_cast<std::size_t>(o.max_frames)) {
    samples->resize(static_cast<std::size_t>(o.max_frames));
  }
  const auto held_out = static_cast<std::size_t>(std::ceil(o.validation_share * static_cast<double>(samples->size())));
  if (samples->size() < 4 || held_out == 0 || held_out >= samples->size()) {
    std::cerr << fmt::format("usar-train-hog: {} frames are too few to train and validate\n", samples->size());
    return kExitDataError;
  }
  const std::size_t training_frames = samples->size() - held_out;
  FrameSource source(o);
  std::mt19937 rng(o.seed);
  HogDetector describer(base);
  usard::daemon::TaskPool pool(o.threads);

  // Positives (and their mirror images) and random negatives.
  TrainingSet set;
  std::size_t positives = 0;
  {
    usard::tools::ProgressBar progress(training_frames, "frames (samples)");
    for (std::size_t i = 0; i < training_frames; ++i) {
      const Sample& s = (*samples)[i];
      const cv::Mat frame = source.load(s);
      if (frame.empty()) {
        std::cerr << "\nusar-train-hog: cannot read frame " << i << "\n";
        return kExitIo;
      }
      for (const auto& person : s.truth.positives) {
        cv::Mat crop = windowCrop(frame, windowAround(person), window), mirrored;
        set.add(describe(describer, crop), 1);
        cv::flip(crop, mirrored, 1);
        set.add(describe(describer, mirrored), 1);
        positives += 2;
      }
      std::uniform_real_distribution<double> unit(0.0, 1.0);
      for (int n = 0, tries = 0; n < o.negatives_per_frame && tries < 50 * o.negatives_per_frame; ++tries) {
        const double scale = std::pow(2.0, unit(rng) * 2.0);  // windows 1 to 4 times the model's
        const cv::Rect2d box(unit(rng) * (frame.cols - window.width * scale),
                             unit(rng) * (frame.rows - window.height * scale), window.width * scale,
                             window.height * scale);
        if (box.x < 0 || box.y < 0 || overlapsAny(box, s.truth, 0.1)) continue;
        set.add(describe(describer, windowCrop(frame, box, window)), -1);
        ++n;
      }
      progress.update(i + 1);
    }
  }
  if (positives == 0) {
    std::cerr << "usar-train-hog: no person in the training frames is large enough to train on\n";
    return kExitDataError;
  }
  std::cerr << fmt::format("usar-train-hog: {} positives (mirrored included), {} random negatives\n", positives,
                           set.labels.size() - positives);
  auto model = trainSvm(set, base, o.c);
  if (!model) {
    std::cerr << "usar-train-hog: the SVM did not train\n";
    return kExitDataError;
  }

  // Hard negatives: the detector's own false positives on the training frames.
  std::vector<usard::detection::HogWindow> raw;
  for (int round = 1; round <= o.rounds; ++round) {
    HogDetector hog(*model);
    // The highest-scoring false positives, kept in a min-heap of the round's
    // size so that only windows that may enter it are described.
    using Scored = std::pair<double, std::vector<float>>;
    const auto higher = [](const Scored& a, const Scored& b) { return a.first > b.first; };
    std::vector<Scored> kept;
    const auto capacity = static_cast<std::size_t>(o.hard_negatives_per_round);
    std::size_t false_positives = 0;
    usard::tools::ProgressBar progress(training_frames, fmt::format("frames (hard negatives, round {})", round));
    for (std::size_t i = 0; i < training_frames && capacity > 0; ++i) {
      const Sample& s = (*samples)[i];
      const cv::Mat frame = source.load(s);
      usard::detection::HogDetectOptions options;
      options.hit_threshold = kMarginThreshold;
      hog.detect(frame, options, raw, &pool);
      for (const auto& w : raw) {
        const cv::Rect2d person = usard::detection::shrinkToPerson(w.box);
        if (overlapsAny(person, s.truth, 0.3)) continue;
        ++false_positives;
        if (kept.size() == capacity && w.score <= kept.front().first) continue;
        if (kept.size() == capacity) {
          std::pop_heap(kept.begin(), kept.end(), higher);
          kept.pop_back();
        }
        kept.emplace_back(w.score, describe(describer, windowCrop(frame, cv::Rect2d(w.box), window)));
        std::push_heap(kept.begin(), kept.end(), higher);
      }
      progress.update(i + 1);
    }
    const std::size_t take = kept.size();
    for (const auto& k : kept) set.add(k.second, -1);
    std::cerr << fmt::format(
        "usar-train-hog: round {}: {} windows in the margin off the people, {} added; "
        "retraining on {} samples\n",
        round, false_positives, take, set.labels.size());
    if (take == 0) break;
    model = trainSvm(set, base, o.c);
    if (!model) {
      std::cerr << "usar-train-hog: the SVM did not train\n";
      return kExitDataError;
    }
  }

  // AP on both parts, and Platt on the held-out one.
  HogDetector hog(*model);
  const auto evaluate = [&](std::size_t from, std::size_t to, const char* what,
                            std::vector<std::vector<ScoredBox>>& detections) {
    std::vector<ImageTruth> truth;
    detections.clear();
    usard::tools::ProgressBar progress(to - from, fmt::format("frames ({} AP)", what));
    for (std::size_t i = from; i < to; ++i) {
      const Sample& s = (*samples)[i];
      detections.push_back(detectFrame(hog, source.load(s), pool, kEvaluationThreshold, raw));
      truth.push_back(s.truth);
      progress.update(i - from + 1);
    }
    return usard::detection::evaluateDetections(detections, truth);
  };
  std::vector<std::vector<ScoredBox>> detections;
  const auto training = evaluate(0, training_frames, "training", detections);
  const auto validation = evaluate(training_frames, samples->size(), "validation", detections);
  // Platt's labels: each held-out detection a hit or not, as the AP counted
  // it (those on ignored boxes left out).
  std::vector<double> scores;
  std::vector<std::uint8_t> labels;
  using Outcome = usard::detection::PrecisionRecall::Outcome;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    for (std::size_t k = 0; k < detections[i].size(); ++k) {
      const Outcome outcome = validation.outcomes[i][k];
      if (outcome == Outcome::kIgnored) continue;
      scores.push_back(detections[i][k].score);
      labels.push_back(outcome == Outcome::kHit ? 1 : 0);
    }
  }
  const auto platt = usard::detection::fitPlatt(scores, labels);
  if (platt) {
    model->calibration = platt->calibration;
  } else {
    std::cerr << "usar-train-hog: no Platt calibration: " << platt.error().message << "\n";
  }
  std::ofstream out(o.out);
  out << usard::detection::serializeHogModel(*model);
  if (!out) {
    std::cerr << "usar-train-hog: cannot write " << o.out << "\n";
    return kExitIo;
  }
  std::cout << fmt::format(
      "training:   {} frames, AP {:.4f}, recall {:.4f} ({} people)\n"
      "validation: {} frames, AP {:.4f}, recall {:.4f} ({} people)\n",
      training_frames, training.average_precision, training.recall, training.positives, held_out,
      validation.average_precision, validation.recall, validation.positives);
  if (platt) {
    std::cout << fmt::format("Platt: a {:.4f}, b {:.4f} ({} held-out detections, {} iterations)\n",
                             platt->calibration.a, platt->calibration.b, scores.size(), platt->iterations);
  }
  std::cout << "model: " << o.out << "\n";
  return 0;
}
