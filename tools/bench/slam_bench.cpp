// SLAM costs on one core: the front end per scan on the real CARMEN logs
// (Intel, 180 beams; Freiburg 079, 360 beams) and on synthetic 1081-beam
// Hokuyo scans, each with our defaults and with hector_mapping's schedule
// (4 coarse / 6 fine Gauss-Newton steps, no recovery search) as the
// reference measured in the same run; the branch-and-bound loop-closure
// search, a pose-graph optimisation, EKF steps, and the map's memory per m².
//   build/release/tools/bench/slam_bench [--benchmark_filter=...]

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <numbers>
#include <string>

#include "slam_test_world.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/pose_graph.hpp"
#include "usard/core/state/robot_state_ekf.hpp"
#include "usard/tools/offline_slam.hpp"

namespace usard::slam {
namespace {

struct ScanSequence {
  std::vector<std::vector<Eigen::Vector2d>> points;
  std::vector<Pose2D> odometry;
};

const ScanSequence& carmen(const std::string& name) {
  static std::map<std::string, ScanSequence> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  const std::string path =
      std::string(USARD_SOURCE_DIR) + "/../shared/data/carmen/noisy-odometry/" + name + "-seed1.log.gz";
  auto log = tools::readCarmenFile(path);
  if (!log) {
    std::fprintf(stderr, "%s\n", log.error().message.c_str());
    std::abort();
  }
  ScanSequence seq;
  std::vector<Eigen::Vector2d> pts;
  for (const auto& s : log->scans) {
    const auto g = carmenBeamGeometry(s.ranges_m.size());
    rangesToPoints(s.ranges_m, g.angle_min_rad, g.angle_increment_rad, 0.05, 30.0, {}, pts);
    seq.points.push_back(pts);
    seq.odometry.push_back(s.odometry);
  }
  return cache.emplace(name, std::move(seq)).first->second;
}

/// Synthetic Hokuyo UTM-30LX scans (1081 beams, 270 degrees) along a loop
/// in the test room.
const ScanSequence& hokuyo() {
  static const ScanSequence seq = [] {
    ScanSequence s;
    const auto world = testing::roomWorld();
    for (int i = 0; i < 400; ++i) {
      const double a = 2 * std::numbers::pi * i / 400;
      const Pose2D p{2.5 * std::cos(a) - 0.5, 2.0 * std::sin(a), normalizeAngle(a + std::numbers::pi / 2)};
      s.points.push_back(testing::scanFrom(world, p, 1081, 1.5 * std::numbers::pi, 30.0));
      s.odometry.push_back(p);
    }
    return s;
  }();
  return seq;
}

FrontEndOptions hectorSchedule() {
  FrontEndOptions o;
  o.coarse_iterations = 4;
  o.fine_iterations = 6;
  o.search_enabled = false;
  return o;
}

void runFrontEnd(benchmark::State& state, const ScanSequence& seq, const FrontEndOptions& options) {
  auto fe = std::make_unique<ScanMatchingFrontEnd>(options);
  std::size_t i = 0;
  for (auto _ : state) {
    if (i == seq.points.size()) {
      state.PauseTiming();
      fe = std::make_unique<ScanMatchingFrontEnd>(options);
      i = 0;
      state.ResumeTiming();
    }
    std::optional<Pose2D> prediction;
    if (i > 0) prediction = compose(fe->pose(), between(seq.odometry[i - 1], seq.odometry[i]));
    benchmark::DoNotOptimize(fe->addScan(seq.points[i], prediction));
    ++i;
  }
  state.counters["scans_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  const auto& map = fe->map(0);
  const double area = static_cast<double>(map.knownCells()) * map.resolution() * map.resolution();
  if (area > 0) state.counters["bytes_per_known_m2"] = static_cast<double>(fe->memoryBytes()) / area;
}

void BM_FrontEnd_Intel180(benchmark::State& s) {
  runFrontEnd(s, carmen("intel"), {});
}
void BM_FrontEnd_Intel180_HectorSchedule(benchmark::State& s) {
  runFrontEnd(s, carmen("intel"), hectorSchedule());
}
void BM_FrontEnd_Freiburg360(benchmark::State& s) {
  runFrontEnd(s, carmen("freiburg-079"), {});
}
void BM_FrontEnd_Freiburg360_HectorSchedule(benchmark::State& s) {
  runFrontEnd(s, carmen("freiburg-079"), hectorSchedule());
}
void BM_FrontEnd_Hokuyo1081(benchmark::State& s) {
  runFrontEnd(s, hokuyo(), {});
}
void BM_FrontEnd_Hokuyo1081_HectorSchedule(benchmark::State& s) {
  runFrontEnd(s, hokuyo(), hectorSchedule());
}
BENCHMARK(BM_FrontEnd_Intel180)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_FrontEnd_Intel180_HectorSchedule)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_FrontEnd_Freiburg360)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_FrontEnd_Freiburg360_HectorSchedule)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_FrontEnd_Hokuyo1081)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_FrontEnd_Hokuyo1081_HectorSchedule)->Unit(benchmark::kMicrosecond)->MinTime(2.0);

/// One loop-closure search: a scan against a finished submap, 4 m and
/// 20 degrees around a guess 1 m and 10 degrees off.
void BM_LoopClosureSearch(benchmark::State& state) {
  const ScanSequence& seq = hokuyo();
  FrontEndOptions o;
  ScanMatchingFrontEnd fe(o);
  for (int i = 0; i < 40; ++i)
    fe.insertScan(seq.points[static_cast<std::size_t>(i)], seq.odometry[static_cast<std::size_t>(i)]);
  const BranchAndBoundMatcher matcher(fe.map(0), {});
  const Pose2D truth = seq.odometry[200];
  const Pose2D guess{truth.x + 0.8, truth.y - 0.6, truth.yaw + 10 * std::numbers::pi / 180};
  for (auto _ : state) benchmark::DoNotOptimize(matcher.match(seq.points[200], guess));
}
BENCHMARK(BM_LoopClosureSearch)->Unit(benchmark::kMillisecond);

/// Optimising a pose graph of N nodes in submaps of 10, with loop closures.
void BM_PoseGraphOptimize(benchmark::State& state) {
  const auto n = static_cast<int>(state.range(0));
  for (auto _ : state) {
    state.PauseTiming();
    PoseGraphOptions o;
    o.loop_node_stride = 0;  // constraints only from the front end here
    PoseGraph graph(o);
    const std::vector<Eigen::Vector2d> no_points;
    for (int i = 0; i < n; ++i) {
      const double a = 2 * std::numbers::pi * i / n;
      const Pose2D p{10 * std::cos(a), 10 * std::sin(a), normalizeAngle(a + std::numbers::pi / 2)};
      const std::pair<int, Pose2D> into{i / 10, p};
      (void)graph.addNode(i, p, no_points, {&into, 1});
    }
    state.ResumeTiming();
    graph.optimize();
  }
}
BENCHMARK(BM_PoseGraphOptimize)->Arg(1000)->Arg(5000)->Unit(benchmark::kMillisecond);

void BM_EkfImuStep(benchmark::State& state) {
  auto ekf = std::make_unique<state::RobotStateEkf>();
  ekf->reset(0, 0, 0, 0);
  double t = 0;
  for (auto _ : state) {
    t += 0.01;
    ekf->addImu(t, {0.0, 0.0, 0.1}, 0.0, 0.0, 0.01);
  }
}
BENCHMARK(BM_EkfImuStep)->Unit(benchmark::kMicrosecond);

void BM_EkfSlamUpdate(benchmark::State& state) {
  auto ekf = std::make_unique<state::RobotStateEkf>();
  ekf->reset(0, 0, 0, 0);
  const Eigen::Matrix3d c = Eigen::Matrix3d::Identity() * 1e-4;
  double t = 0;
  for (auto _ : state) {
    t += 1e-6;  // a measurement at (almost) the filter's time: the update alone
    ekf->addSlamPose(t, 0.0, 0.0, 0.0, c);
  }
}
BENCHMARK(BM_EkfSlamUpdate)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace usard::slam

BENCHMARK_MAIN();
