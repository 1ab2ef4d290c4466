// Loop closure in real time, as the daemon runs it: a front end fed 1081-beam
// scans at 40 Hz (a Hokuyo UTM-30LX) on the main thread, paced by the wall
// clock, and the daemon's LoopClosureWorker on a thread of its own, fed the
// way the fusion thread feeds it (finished submaps, then each inserted scan
// as a node through the bounded queue; a full queue drops the node and
// counts it). The scans come from a generated building's robot path.
//
// Two runs in one process, on the same scans: the front end alone (the
// reference), then with loop closure beside it. It prints the front end's
// time per scan in both (their ratio says whether loop closure holds it
// back on a 2-core machine), deadline misses, and the loop-closure backlog:
// nodes pushed but not yet searched, sampled at every scan, its maximum and
// the time the worker needs after the last scan to catch up.
//
//   build/release/tools/bench/loop_closure_backlog [--building 1003] [--seconds 180]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "usard/core/slam/front_end.hpp"
#include "usard/daemon/config.hpp"
#include "usard/daemon/loop_closure_worker.hpp"
#include "usard/hal/sim/scenario_generator.hpp"
#include "usard/hal/sim/sim_world.hpp"

namespace {

using usard::Pose2D;
namespace slam = usard::slam;

struct Scan {
  std::vector<float> ranges;
  Pose2D odometry;
};

constexpr int kBeams = 1081;
constexpr double kFov = 1.5 * std::numbers::pi;
constexpr double kRateHz = 40.0;

std::vector<Scan> recordScans(const usard::hal::sim::SimWorld& world, double seconds) {
  std::vector<Scan> scans;
  std::mt19937_64 rng(7);
  const auto gauss = [&](double sigma) {
    const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    return sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  };
  const auto start = world.motion().front().time;
  const auto end = world.motion().back().time;
  Pose2D odometry{};
  std::optional<Pose2D> last;
  for (int k = 0;; ++k) {
    const auto t = start + std::chrono::duration_cast<usard::Duration>(std::chrono::duration<double>(k / kRateHz));
    if (t > end || k / kRateHz > seconds) break;
    const Pose2D truth = world.robotAt(t).pose;
    if (last) {
      // Wheel odometry with a few percent of noise per step.
      Pose2D step = slam::between(*last, truth);
      const double d = std::hypot(step.x, step.y);
      step.x += gauss(0.02 * d + 0.0005);
      step.y += gauss(0.02 * d + 0.0005);
      step.yaw += gauss(0.02 * std::fabs(step.yaw) + 0.01 * d + 0.0005);
      odometry = slam::compose(odometry, step);
    }
    last = truth;
    Scan s;
    s.odometry = odometry;
    s.ranges.resize(kBeams);
    for (int i = 0; i < kBeams; ++i) {
      const double a = truth.yaw - kFov / 2 + kFov * i / (kBeams - 1);
      const double r = world.castRay({truth.x, truth.y}, a, 30.0);
      s.ranges[static_cast<std::size_t>(i)] = std::isfinite(r) ? static_cast<float>(r + gauss(0.01)) : 0.0F;
    }
    scans.push_back(std::move(s));
  }
  return scans;
}

struct RunResult {
  std::vector<double> front_end_ms;
  std::size_t deadline_misses{0};
  std::size_t nodes_pushed{0};
  std::size_t nodes_dropped{0};
  std::size_t max_backlog{0};
  double mean_backlog{0.0};
  double catch_up_s{0.0};
  usard::slam::PoseGraphStatistics graph{};
};

RunResult run(const std::vector<Scan>& scans, bool loop_closure) {
  slam::FrontEndOptions fe;  // the daemon's defaults: 3 levels, submaps of 10 scans, its own matching map
  const usard::daemon::SlamConfig daemon_slam;
  fe.submap_scans = loop_closure ? daemon_slam.submap_scans : 0;
  fe.matching_scans = daemon_slam.matching_scans;
  slam::ScanMatchingFrontEnd front_end(fe);
  usard::daemon::LoopClosureWorker::Options lc;
  lc.graph.loop_node_stride = 1;  // as the daemon: every inserted scan
  usard::daemon::LoopClosureWorker worker(lc);
  std::jthread thread;
  if (loop_closure) thread = std::jthread([&](const std::stop_token& st) { worker.run(st); });
  RunResult out;
  std::vector<Eigen::Vector2d> points;
  std::optional<Pose2D> last_odometry;
  const double angle_increment = kFov / (kBeams - 1);
  const auto period = std::chrono::duration<double>(1.0 / kRateHz);
  const auto t0 = std::chrono::steady_clock::now();
  double backlog_sum = 0.0;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * k));
    const Scan& s = scans[k];
    const auto start = std::chrono::steady_clock::now();
    slam::rangesToPoints(s.ranges, -kFov / 2, angle_increment, 0.1, 30.0, {}, points);
    std::optional<Pose2D> prediction;
    if (last_odometry) prediction = slam::compose(front_end.pose(), slam::between(*last_odometry, s.odometry));
    last_odometry = s.odometry;
    const slam::FrontEndResult r = front_end.addScan(points, prediction);
    if (loop_closure) {
      while (auto submap = front_end.popFinishedSubmap()) (void)worker.pushSubmap(std::move(submap));
      if (r.inserted_count > 0) {
        usard::daemon::LoopClosureNode& node = worker.scratchNode();
        usard::daemon::fillLoopClosureNode(node, r, points, static_cast<double>(k) / kRateHz);
        if (worker.pushNode(node)) {
          ++out.nodes_pushed;
        } else {
          ++out.nodes_dropped;
        }
      }
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    out.front_end_ms.push_back(ms);
    if (ms > 1000.0 / kRateHz) ++out.deadline_misses;
    if (loop_closure) {
      const std::size_t backlog = out.nodes_pushed - worker.nodesProcessed();
      out.max_backlog = std::max(out.max_backlog, backlog);
      backlog_sum += static_cast<double>(backlog);
    }
  }
  if (loop_closure) {
    const auto end = std::chrono::steady_clock::now();
    while (worker.nodesProcessed() < out.nodes_pushed) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    out.catch_up_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - end).count();
    out.mean_backlog = backlog_sum / static_cast<double>(scans.size());
    out.graph = worker.report().graph;
    thread.request_stop();
    worker.wake();
  }
  return out;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Loop closure beside a 40 Hz, 1081-beam front end in real time: backlog and the front end's time"};
  std::uint64_t building = 1003;
  double seconds = 180.0;
  app.add_option("--building", building, "generated building (usar-sim generate --seed)")->capture_default_str();
  app.add_option("--seconds", seconds, "mission seconds to run (real time, twice)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  const auto generated = usard::hal::sim::generateScenario(building);
  const auto scenario = usard::hal::sim::loadScenarioText(generated.yaml, "generated");
  if (!scenario) {
    std::fprintf(stderr, "building %llu: %s\n", static_cast<unsigned long long>(building),
                 scenario.error().front().format().c_str());
    return 1;
  }
  const auto world = usard::hal::sim::SimWorld::fromScenario(*scenario, std::chrono::hours(6));
  if (!world) {
    std::fprintf(stderr, "%s\n", world.error().message.c_str());
    return 1;
  }
  const std::vector<Scan> scans = recordScans(*world, seconds);
  std::printf("building %llu: %zu scans of %d beams at %.0f Hz (%.0f s), on %u hardware threads\n",
              static_cast<unsigned long long>(building), scans.size(), kBeams, kRateHz,
              static_cast<double>(scans.size()) / kRateHz, std::thread::hardware_concurrency());
  const RunResult alone = run(scans, false);
  const RunResult with = run(scans, true);
  const auto line = [](const char* name, const RunResult& r) {
    std::printf("%-28s front end p50 %6.2f ms  p99 %6.2f ms  max %7.2f ms  deadline (25 ms) misses %zu\n", name,
                quantile(r.front_end_ms, 0.5), quantile(r.front_end_ms, 0.99), quantile(r.front_end_ms, 1.0),
                r.deadline_misses);
  };
  line("front end alone", alone);
  line("with loop closure beside", with);
  std::printf("ratio (with / alone): p50 %.2f  p99 %.2f\n",
              quantile(with.front_end_ms, 0.5) / std::max(1e-9, quantile(alone.front_end_ms, 0.5)),
              quantile(with.front_end_ms, 0.99) / std::max(1e-9, quantile(alone.front_end_ms, 0.99)));
  const auto& g = with.graph;
  std::printf(
      "loop closure: %zu nodes pushed, %zu dropped (queue full); backlog mean %.2f max %zu nodes; caught up %.2f s "
      "after the last scan\n",
      with.nodes_pushed, with.nodes_dropped, with.mean_backlog, with.max_backlog, with.catch_up_s);
  std::printf(
      "  search %.1f s total (%.1f ms per node), optimisation %.1f s total over %zu; %zu closures, %zu "
      "ambiguous, %zu poor, %zu inconsistent\n",
      g.total_search_s, 1e3 * g.total_search_s / static_cast<double>(std::max<std::size_t>(1, g.nodes)),
      g.total_optimization_s, g.optimizations, g.loop_closures, g.ambiguous_closures, g.poor_closures,
      g.rejected_closures);
  return 0;
}
