// World-model costs on one core: one frame's step with 50 objects and 20
// hypotheses (joint association, Kalman updates, negative evidence with its
// ray casts through a mapped room), the association alone (the Hungarian
// solver against the greedy nearest-neighbour it replaces, measured in the
// same run), and the visibility test of negative evidence per object.
//   build/release/tools/bench/world_model_bench [--benchmark_filter=...]
// A frame's budget is the camera's period: 100 ms at the visual camera's
// 10 Hz.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/core/worldmodel/assignment.hpp"
#include "usard/core/worldmodel/grid_map_query.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::worldmodel {
namespace {

/// A 20 m x 20 m room, its walls scanned from the middle.
slam::LogOddsGrid room() {
  slam::LogOddsGridOptions o;
  o.resolution_m = 0.05;
  slam::LogOddsGrid g(o);
  std::vector<Eigen::Vector2d> ends;
  for (int i = 0; i < 1440; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 1440.0;
    const double c = std::cos(a), s = std::sin(a);
    const double t = std::min(10.0 / std::max(std::abs(c), 1e-9), 10.0 / std::max(std::abs(s), 1e-9));
    ends.emplace_back(t * c, t * s);
  }
  for (int k = 0; k < 5; ++k) g.applyScan({0.0, 0.0}, ends);
  return g;
}

struct Scene {
  slam::LogOddsGrid grid = room();
  GridMapQuery map{grid, Pose2D{}};
  WorldModel model{WorldModelOptions{}};
  std::vector<Eigen::Vector3d> truth;
  std::vector<Hypothesis> hypotheses;
  std::vector<HypothesisResult> results;
  Frame frame;
  std::mt19937 rng{7};

  Scene() {
    // 50 objects ahead of the robot, 1 m apart in depth and 0.5 m across
    // (farther than objects merge), most in the camera's view and range.
    std::uniform_real_distribution<double> height(0.1, 1.2);
    for (int i = 0; i < 50; ++i) {
      WorldObject o;
      o.id = static_cast<std::uint32_t>(i + 1);
      o.position = {1.5 + (i / 10), -2.25 + 0.5 * (i % 10), height(rng)};
      o.covariance = Eigen::Matrix3d::Identity() * 0.02;
      o.confidence = 0.6;
      o.state = ObjectState::kActive;
      model.restore(o);
      truth.push_back(o.position);
    }
    frame.sensor = Sensor::kThermal;
    frame.robot.covariance = Eigen::Matrix3d::Identity() * 1e-4;
    frame.frustum.max_range_m = 6.0;
    frame.frustum.half_horizontal_fov_rad = 0.6;
    frame.frustum.half_vertical_fov_rad = 0.6;
    results.resize(20);
  }

  /// 20 noisy re-observations of 20 of the objects.
  void makeFrame(double t) {
    hypotheses.clear();
    const SensorView view(frame.robot.pose, frame.mount);
    std::normal_distribution<double> noise(0.0, 0.02);
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d& p = truth[static_cast<std::size_t>((k * 7 + static_cast<int>(t)) % 50)];
      Hypothesis h;
      h.z = view.project(p) + Eigen::Vector3d(noise(rng), noise(rng) * 0.1, noise(rng) * 0.1);
      h.covariance = Eigen::Vector3d(0.01, 0.001, 0.001).asDiagonal();
      h.distance_source = DistanceSource::kLaser;
      h.score = 0.7;
      hypotheses.push_back(h);
    }
    frame.time_s = t;
    frame.hypotheses = hypotheses;
  }
};

void BM_WorldModelStep50Objects20Hypotheses(benchmark::State& state) {
  Scene scene;
  double t = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    scene.makeFrame(t);
    t += 1.0;
    state.ResumeTiming();
    scene.model.update(scene.frame, &scene.map, scene.results);
    benchmark::DoNotOptimize(scene.results.data());
  }
  state.counters["objects"] = static_cast<double>(scene.model.objects().size());
}
BENCHMARK(BM_WorldModelStep50Objects20Hypotheses)->Unit(benchmark::kMicrosecond);

/// The association alone, 20 hypotheses x 50 objects: the Hungarian
/// solver, and (the reference) a greedy nearest neighbour on the same costs.
std::vector<double> costMatrix() {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 20.0);
  std::vector<double> c(20 * 50);
  for (auto& v : c) v = u(rng);
  return c;
}

void BM_AssociationHungarian20x50(benchmark::State& state) {
  const std::vector<double> cost = costMatrix();
  GlobalNearestNeighbour gnn;
  gnn.reserve(20, 50);
  std::vector<int> out(20);
  for (auto _ : state) {
    gnn.associate(cost, 20, 50, 11.34, out);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_AssociationHungarian20x50)->Unit(benchmark::kMicrosecond);

void BM_AssociationGreedyReference20x50(benchmark::State& state) {
  const std::vector<double> cost = costMatrix();
  std::vector<int> out(20);
  std::vector<char> taken(50);
  for (auto _ : state) {
    std::fill(taken.begin(), taken.end(), 0);
    for (int r = 0; r < 20; ++r) {
      int best = -1;
      double best_c = 11.34;
      for (int c = 0; c < 50; ++c) {
        const double v = cost[static_cast<std::size_t>(r * 50 + c)];
        if (taken[static_cast<std::size_t>(c)] == 0 && v < best_c) {
          best_c = v;
          best = c;
        }
      }
      out[static_cast<std::size_t>(r)] = best;
      if (best >= 0) taken[static_cast<std::size_t>(best)] = 1;
    }
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_AssociationGreedyReference20x50)->Unit(benchmark::kMicrosecond);

/// Negative evidence's visibility test for one object: a ray cast through
/// the map from the camera to the object, 1 to 5.5 m.
void BM_VisibilityRayCastPerObject(benchmark::State& state) {
  Scene scene;
  std::size_t i = 0;
  for (auto _ : state) {
    const Eigen::Vector3d& p = scene.truth[i++ % scene.truth.size()];
    auto hit = scene.map.firstOccupied({0.15, 0.0}, p.head<2>(), 6.0);
    benchmark::DoNotOptimize(hit);
  }
}
BENCHMARK(BM_VisibilityRayCastPerObject)->Unit(benchmark::kNanosecond);

}  // namespace
}  // namespace usard::worldmodel

BENCHMARK_MAIN();
