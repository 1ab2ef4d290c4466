// HOG detection cost per 640x480 frame: usard's engine and
// cv::HOGDescriptor::detectMultiScale on the same PETS 2009 frames, with the
// same detector (OpenCV's default 64x128 and Daimler 48x96 people models)
// and parameters (window step 8x8, scale step 1.05, no padding, hit
// threshold 0, raw windows without grouping), on 1 and 2 threads.
//   build/release/tools/bench/hog_bench [--benchmark_filter=...]
// The ratio is OpenCV's time over ours for the same detector and threads.
// BM_Paired measures both on every frame, alternating which goes first, so
// that the machine's drifting speed (shared and noisy) cancels out of its
// speedup counter; BM_OpenCv and BM_Usard time each alone.

#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/hog_engine.hpp"
#include "usard/core/detection/hog_opencv.hpp"
#include "usard/core/sanitizers.hpp"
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

/// OpenCV's detector with the model's window and weights.
cv::HOGDescriptor openCvFor(const HogModel& m) {
  return usard::detection::toOpenCvDescriptor(m);
}

void BM_OpenCv(benchmark::State& state, bool daimler) {
  const int threads = static_cast<int>(state.range(0));
  const HogModel m = model(daimler);
  cv::HOGDescriptor hog = openCvFor(m);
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

/// OpenCV and ours on the same frames, one after the other (the order
/// alternating), each timed on its own: the speedup is their ratio under the
/// same conditions.
void BM_Paired(benchmark::State& state, bool daimler) {
  const int threads = static_cast<int>(state.range(0));
  const HogModel m = model(daimler);
  cv::HOGDescriptor hog = openCvFor(m);
  usard::detection::HogDetector ours(m);
  usard::daemon::TaskPool pool(threads);
  // OpenCV's pool is idle while ours runs: our pass calls nothing of
  // OpenCV's that runs in parallel.
  const int before = cv::getNumThreads();
  cv::setNumThreads(threads);
  usard::detection::HogDetectOptions options;
  std::vector<usard::detection::HogWindow> windows;
  std::vector<cv::Rect> boxes;
  std::vector<double> weights;
  using Clock = std::chrono::steady_clock;
  double opencv_s = 0, ours_s = 0;
  std::size_t i = 0;
  for (auto _ : state) {
    const cv::Mat& frame = frames()[i % frames().size()];
    const auto runOpenCv = [&] {
      const auto t0 = Clock::now();
      hog.detectMultiScale(frame, boxes, weights, 0.0, cv::Size(8, 8), cv::Size(0, 0), 1.05, 0.0, false);
      opencv_s += std::chrono::duration<double>(Clock::now() - t0).count();
    };
    const auto runOurs = [&] {
      const auto t0 = Clock::now();
      ours.detect(frame, options, windows, &pool);
      ours_s += std::chrono::duration<double>(Clock::now() - t0).count();
    };
    const auto start = Clock::now();
    if (i % 2 == 0) {
      runOpenCv();
      runOurs();
    } else {
      runOurs();
      runOpenCv();
    }
    ++i;
    state.SetIterationTime(std::chrono::duration<double>(Clock::now() - start).count());
  }
  cv::setNumThreads(before);
  const auto n = static_cast<double>(state.iterations());
  state.counters["opencv_ms"] = 1e3 * opencv_s / n;
  state.counters["usard_ms"] = 1e3 * ours_s / n;
  state.counters["speedup"] = opencv_s / ours_s;
}

/// The CUDA engine on the same frames (where this build has it and a device
/// exists; otherwise the benchmark reports why and is skipped).
void BM_UsardCuda(benchmark::State& state, bool daimler) {
  auto choice = usard::detection::makeHogEngine(usard::detection::HogBackend::kCuda, model(daimler), nullptr);
  if (choice.engine->name() != "cuda") {
    state.SkipWithError(choice.fallback_reason.c_str());
    for (auto _ : state) {
    }
    return;
  }
  usard::detection::HogDetectOptions options;
  std::vector<usard::detection::HogWindow> windows;
  (void)choice.engine->detect(frames()[0], options, windows);  // warm-up: buffers, module load
  std::size_t i = 0, found = 0;
  for (auto _ : state) {
    if (const auto st = choice.engine->detect(frames()[i++ % frames().size()], options, windows); !st) {
      state.SkipWithError(st.error().message.c_str());
      break;
    }
    found += windows.size();
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["windows_per_frame"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}

// The machine's sustained multiply-add rate on data in L1, vectorised as
// the engine's kernels are (with the same AVX2 clone on x86-64): the
// denominator of the lower bound below.
#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(USARD_SANITIZED)
__attribute__((target_clones("avx2", "default")))
#endif
#endif
float multiplyAddLoop(const float* x, const float* w, int rounds) {
  float acc[64] = {};
  for (int r = 0; r < rounds; ++r) {
    for (int k = 0; k < 64; ++k) {
      const float wk = w[k];
      for (int l = 0; l < 64; ++l) acc[l] += x[l] * wk;
    }
  }
  float sum = 0;
  for (float a : acc) sum += a;
  return sum;
}

double multiplyAddsPerSecond() {
  std::vector<float> x(64, 1e-3F), w(64, 1e-3F);
  const int rounds = 20000;
  double best = 0;
  for (int attempt = 0; attempt < 5; ++attempt) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(multiplyAddLoop(x.data(), w.data(), rounds));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    best = std::max(best, 64.0 * 64.0 * rounds / s);
  }
  return best;
}

/// Our engine on one thread with its stage timing on: per-frame ms of each
/// stage, and the floor the arithmetic alone sets (the operation counts
/// below over the measured multiply-add rate; memory traffic ignored).
void BM_UsardStages(benchmark::State& state, bool daimler) {
  usard::detection::HogDetector hog(model(daimler));
  const int before = cv::getNumThreads();
  cv::setNumThreads(1);
  usard::detection::HogDetectOptions options;
  std::vector<usard::detection::HogWindow> windows;
  hog.enableStageTiming(true);
  hog.detect(frames()[0], options, windows);  // warm-up, not counted
  hog.resetStageTimes();
  std::size_t i = 0;
  for (auto _ : state) hog.detect(frames()[i++ % frames().size()], options, windows);
  cv::setNumThreads(before);
  const auto t = hog.stageTimes();
  const double n = static_cast<double>(state.iterations());
  const auto per_frame_ms = [&](double s) { return 1e3 * s / n; };
  state.counters["resize_ms"] = per_frame_ms(t.resize_s);
  state.counters["gradients_ms"] = per_frame_ms(t.gradients_s);
  state.counters["histograms_ms"] = per_frame_ms(t.histograms_s);
  state.counters["normalization_ms"] = per_frame_ms(t.normalization_s);
  state.counters["svm_ms"] = per_frame_ms(t.scoring_s);
  // Operation counts per frame, in multiply-add equivalents:
  //   gradients: 3 channels x (2 differences, 2 squares, 1 sum) + the
  //     channel choice, magnitude and angle, about 24 per padded pixel;
  //   histograms: 8 per pixel along the row (two bins, two cells, two
  //     blocks) + 10 along the columns (20 values per block column, two
  //     open block rows, every 8 pixels... per pixel: 2 x 2 x 20 / 8);
  //   normalisation: about 5 per histogram value (36 per block);
  //   SVM: one per descriptor value per window.
  const double rate = multiplyAddsPerSecond();
  const double pixels = static_cast<double>(t.pixels) / n, blocks = static_cast<double>(t.blocks) / n;
  const double scored = static_cast<double>(t.windows) / n;
  const auto& p = hog.model().parameters;
  const double gradient_ops = 24.0 * pixels, histogram_ops = 18.0 * pixels;
  const double normalization_ops = 5.0 * p.blockHistogramSize() * blocks;
  const double svm_ops = static_cast<double>(p.descriptorSize()) * scored;
  state.counters["multiply_adds_per_ns"] = rate * 1e-9;
  state.counters["floor_gradients_ms"] = 1e3 * gradient_ops / rate;
  state.counters["floor_histograms_ms"] = 1e3 * histogram_ops / rate;
  state.counters["floor_normalization_ms"] = 1e3 * normalization_ops / rate;
  state.counters["floor_svm_ms"] = 1e3 * svm_ops / rate;
  state.counters["floor_total_ms"] = 1e3 * (gradient_ops + histogram_ops + normalization_ops + svm_ops) / rate;
  state.counters["windows_scored"] = scored;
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
BENCHMARK_CAPTURE(BM_Paired, default_64x128, false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->MinTime(6.0);
BENCHMARK_CAPTURE(BM_Paired, daimler_48x96, true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->MinTime(6.0);
BENCHMARK_CAPTURE(BM_UsardCuda, default_64x128, false)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK_CAPTURE(BM_UsardCuda, daimler_48x96, true)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK_CAPTURE(BM_UsardStages, default_64x128, false)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK_CAPTURE(BM_UsardStages, daimler_48x96, true)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
