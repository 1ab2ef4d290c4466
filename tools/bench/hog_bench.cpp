// HOG detection cost per 640x480 frame: usard's engine and
// cv::HOGDescriptor::detectMultiScale on the same PETS 2009 frames, with the
// same detector (OpenCV's default 64x128 and Daimler 48x96 people models)
// and parameters (window step 8x8, scale step 1.05, no padding, hit
// threshold 0, raw windows without grouping), on 1 and 2 threads.
//   build/release/tools/bench/hog_bench [--benchmark_filter=...]
// The ratio is OpenCV's time over ours for the same detector and threads.

#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/videoio.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "usard/core/detection/hog.hpp"
#include "usard/daemon/task_pool.hpp"

namespace {

using usard::detection::HogModel;

/// Every 40th of the first 400 PETS frames, scaled to 640x480.
const std::vector<cv::Mat>& frames() {
  static const std::vector<cv::Mat> out = [] {
    std::vector<cv::Mat> f;
    const std::string path = std::string(USARD_SOURCE_DIR) + "/../shared/data/pets09-s2l1/vtest.avi";
    cv::VideoCapture video(path);
    cv::Mat frame, small;
    for (int i = 0; i < 400 && video.read(frame); ++i) {
      if (i % 40 != 0) continue;
      cv::resize(frame, small, {640, 480}, 0, 0, cv::INTER_AREA);
      f.push_back(small.clone());
    }
    if (f.empty()) {
      std::fprintf(stderr, "cannot read %s\n", path.c_str());
      std::abort();
    }
    return f;
  }();
  return out;
}

HogModel model(bool daimler) {
  return daimler ? HogModel::openCvDaimlerPeople() : HogModel::openCvDefaultPeople();
}

void BM_OpenCv(benchmark::State& state, bool daimler) {
  const int threads = static_cast<int>(state.range(0));
  const HogModel m = model(daimler);
  cv::HOGDescriptor hog;
  hog.winSize = m.parameters.window;
  std::vector<float> detector = m.weights;
  detector.push_back(static_cast<float>(m.bias));
  hog.setSVMDetector(detector);
  const int before = cv::getNumThreads();
  cv::setNumThreads(threads);
  std::vector<cv::Rect> boxes;
  std::vector<double> weights;
  std::size_t i = 0, found = 0;
  for (auto _ : state) {
    hog.detectMultiScale(frames()[i++ % frames().size()], boxes, weights, 0.0, cv::Size(8, 8), cv::Size(0, 0), 1.05,
                         0.0, false);
    found += boxes.size();
  }
  cv::setNumThreads(before);
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["windows_per_frame"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}

void BM_Usard(benchmark::State& state, bool daimler) {
  const int threads = static_cast<int>(state.range(0));
  usard::detection::HogDetector hog(model(daimler));
  usard::daemon::TaskPool pool(threads);
  // Our threads are the pool's; OpenCV's own pool (used inside cv::resize
  // and cv::cartToPolar) would only compete with them.
  const int before = cv::getNumThreads();
  cv::setNumThreads(1);
  usard::detection::HogDetectOptions options;
  std::vector<usard::detection::HogWindow> windows;
  std::size_t i = 0, found = 0;
  for (auto _ : state) {
    hog.detect(frames()[i++ % frames().size()], options, windows, &pool);
    found += windows.size();
  }
  cv::setNumThreads(before);
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["windows_per_frame"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}

BENCHMARK_CAPTURE(BM_OpenCv, default_64x128, false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK_CAPTURE(BM_Usard, default_64x128, false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK_CAPTURE(BM_OpenCv, daimler_48x96, true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK_CAPTURE(BM_Usard, daimler_48x96, true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
