// Objects from bearings alone: rays at one victim from a moving robot cross
// where it is, within their noise; rays from one place, parallel rays and
// two rays at two different things (a ghost) make nothing; and in the
// model, bearing-only hypotheses of a victim the laser never sees create
// one object near it, which later bearings update.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Cholesky>

#include "usard/core/worldmodel/bearing_triangulation.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::worldmodel {
namespace {

constexpr double kAngleSigma = 0.01;  // rad

TriangulationOptions enabled() {
  TriangulationOptions o;
  o.enabled = true;
  return o;
}

/// A ray from `from` at `target`, its direction off by `noise` (rad) in
/// bearing and elevation.
BearingRay rayAt(const Eigen::Vector3d& from, const Eigen::Vector3d& target, double time_s, double bearing_noise = 0.0,
                 double elevation_noise = 0.0) {
  const Eigen::Vector3d d = (target - from).normalized();
  const double bearing = std::atan2(d.y(), d.x()) + bearing_noise;
  const double elevation = std::asin(d.z()) + elevation_noise;
  BearingRay r;
  r.time_s = time_s;
  r.origin = from;
  r.direction = {std::cos(elevation) * std::cos(bearing), std::cos(elevation) * std::sin(bearing), std::sin(elevation)};
  r.angular_variance = kAngleSigma * kAngleSigma;
  r.position_variance = 1e-4;
  r.lambda = 0.4;
  return r;
}

TEST(BearingTriangulator, RaysFromAMovingRobotCrossAtTheVictimWithinTheirCovariance) {
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, kAngleSigma);
  const Eigen::Vector3d victim(4.0, 1.5, 0.2);
  int inside_3_sigma = 0, within_1m = 0;
  constexpr int kTrials = 200;
  for (int trial = 0; trial < kTrials; ++trial) {
    BearingTriangulator t(enabled());
    std::optional<Triangulation> found;
    int rays = 0;
    // The robot drives along y = 0 at 0.3 m a frame, the camera 0.5 m up.
    for (int i = 0; i < 12 && !found; ++i, ++rays) {
      found = t.addOrTriangulate(rayAt({0.3 * i, 0.0, 0.5}, victim, i, noise(rng), noise(rng)));
    }
    ASSERT_TRUE(found.has_value()) << "trial " << trial;
    // A standard deviation of 0.3 m at 4.3 m takes about 1.5 m of travel.
    EXPECT_LE(rays, 8);
    EXPECT_GE(found->views, 3);
    EXPECT_EQ(found->rays.size() + t.kept(), static_cast<std::size_t>(rays)) << "the rays it used are not kept";
    const Eigen::Vector3d e = found->position - victim;
    within_1m += e.head<2>().norm() < 1.0 ? 1 : 0;
    inside_3_sigma += e.dot(found->covariance.ldlt().solve(e)) <= 14.16 ? 1 : 0;  // chi2(3) 99.7%
  }
  // The covariance is honest: about 99.7% of the errors lie inside 3 sigma;
  // and it is small enough to be found by the evaluation's rule.
  EXPECT_GE(inside_3_sigma, kTrials * 95 / 100);
  EXPECT_GE(within_1m, kTrials * 98 / 100);
}

TEST(BearingTriangulator, RaysFromOnePlaceOrParallelRaysMakeNothing) {
  const Eigen::Vector3d victim(4.0, 1.5, 0.2);
  BearingTriangulator standing(enabled());
  for (int i = 0; i < 20; ++i) {
    // The robot turns in place: many directions, no baseline.
    EXPECT_FALSE(standing.addOrTriangulate(rayAt({0, 0, 0.5}, victim + Eigen::Vector3d(0, 0.05 * i, 0), i)));
  }
  BearingTriangulator parallel(enabled());
  for (int i = 0; i < 20; ++i) {
    // Something far away straight ahead while the robot drives towards it.
    EXPECT_FALSE(parallel.addOrTriangulate(rayAt({0.2 * i, 0, 0.5}, {200.0, 0, 0.5}, i)));
  }
}

TEST(BearingTriangulator, TwoRaysAtTwoThingsMakeNoGhostAndTheThirdViewFindsTheRealOne) {
  const Eigen::Vector3d a(4.0, 2.0, 0.2), b(4.0, -2.0, 0.2);
  BearingTriangulator t(enabled());
  // A from (0,0), B from (1,0): they cross at a ghost between them.
  EXPECT_FALSE(t.addOrTriangulate(rayAt({0.0, 0, 0.5}, a, 0)));
  EXPECT_FALSE(t.addOrTriangulate(rayAt({1.0, 0, 0.5}, b, 1)));
  // A again from a second place: with the first, two views of A only.
  EXPECT_FALSE(t.addOrTriangulate(rayAt({2.0, 0, 0.5}, a, 2)));
  // A third view of A: A, not the ghost.
  const auto found = t.addOrTriangulate(rayAt({3.0, 0, 0.5}, a, 3));
  ASSERT_TRUE(found.has_value());
  EXPECT_LT((found->position - a).norm(), 0.05);
  EXPECT_EQ(found->views, 3);
  EXPECT_EQ(t.kept(), 1U) << "the ray at B stays";
}

TEST(BearingTriangulator, RaysOlderThanTheWindowAndOfAnotherClassDoNotCount) {
  const Eigen::Vector3d victim(4.0, 1.5, 0.2);
  TriangulationOptions o = enabled();
  o.window_s = 5.0;
  BearingTriangulator t(o);
  EXPECT_FALSE(t.addOrTriangulate(rayAt({0.0, 0, 0.5}, victim, 0.0)));
  BearingRay hazmat = rayAt({0.5, 0, 0.5}, victim, 1.0);
  hazmat.object_class = ObjectClass::kHazmat;
  EXPECT_FALSE(t.addOrTriangulate(hazmat));
  EXPECT_FALSE(t.addOrTriangulate(rayAt({1.0, 0, 0.5}, victim, 10.0))) << "the first ray is forgotten";
  EXPECT_EQ(t.kept(), 1U) << "the hazmat ray went with the first one's window";
  EXPECT_FALSE(t.addOrTriangulate(rayAt({1.5, 0, 0.5}, victim, 11.0)));
  EXPECT_TRUE(t.addOrTriangulate(rayAt({2.0, 0, 0.5}, victim, 12.0)).has_value());
}

TEST(BearingTriangulator, OffItKeepsNothingAndMakesNothing) {
  BearingTriangulator off({});
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(off.addOrTriangulate(rayAt({0.3 * i, 0, 0.5}, {4.0, 1.5, 0.2}, i)));
  EXPECT_EQ(off.kept(), 0U);
}

TEST(BearingTriangulator, AFullStoreDropsItsOldestRayAndCountsIt) {
  TriangulationOptions o = enabled();
  o.max_rays = 4;
  BearingTriangulator t(o);
  for (int i = 0; i < 6; ++i) {
    (void)t.addOrTriangulate(rayAt({0, 0, 0.5}, {4.0, -3.0 + i, 0.2}, i));  // one place: nothing crosses
  }
  EXPECT_EQ(t.kept(), 4U);
  EXPECT_EQ(t.displaced(), 2U);
}

TEST(WorldModel, BearingOnlyHypothesesFromAMovingRobotCreateOneObjectThatLaterBearingsUpdate) {
  WorldModelOptions options;
  options.triangulation = enabled();
  WorldModel model(options);
  SensorMount mount;
  mount.z_m = 0.5;
  const Eigen::Vector3d victim(3.5, 1.2, 0.15);  // lying under the laser's plane
  std::vector<HypothesisResult> results(1);
  std::vector<HypothesisOutcome> outcomes;
  for (int i = 0; i < 12; ++i) {
    Frame f;
    f.sensor = Sensor::kThermal;
    f.time_s = 0.2 * i;
    f.robot.pose = {0.25 * i, 0.0, 0.1};
    f.robot.covariance = Eigen::Vector3d(1e-4, 1e-4, 1e-5).asDiagonal();
    f.mount = mount;
    f.frustum = {0.8, 0.6, 0.3, 6.0};
    const SensorView view(f.robot.pose, mount);
    std::vector<Hypothesis> hyps(1);
    hyps[0].z = view.project(victim);
    hyps[0].covariance = Eigen::Vector3d(100.0, kAngleSigma * kAngleSigma, kAngleSigma * kAngleSigma).asDiagonal();
    hyps[0].distance_source = DistanceSource::kNone;
    hyps[0].score = 0.6;
    f.hypotheses = hyps;
    model.update(f, nullptr, results);
    outcomes.push_back(results[0].outcome);
  }
  ASSERT_EQ(model.objects().size(), 1U);
  const WorldObject& o = model.objects()[0];
  EXPECT_LT((o.position - victim).head<2>().norm(), 0.15);
  // Rays until they cross, one object, then updates.
  std::size_t i = 0;
  while (i < outcomes.size() && outcomes[i] == HypothesisOutcome::kNoDistance) ++i;
  EXPECT_GE(i, 2U);
  EXPECT_LE(i, 6U);
  ASSERT_LT(i, outcomes.size());
  EXPECT_EQ(outcomes[i], HypothesisOutcome::kTriangulated);
  for (++i; i < outcomes.size(); ++i) EXPECT_EQ(outcomes[i], HypothesisOutcome::kUpdated) << i;
  EXPECT_EQ(o.hits[static_cast<std::size_t>(Sensor::kThermal)], 12U);
  // Every ray at lambda 0.6, those of the triangulation and the updates: Eq. 8 all the way.
  EXPECT_NEAR(o.confidence, 1.0 - std::pow(0.4, 12), 1e-9);
  EXPECT_EQ(hypothesisOutcomeName(HypothesisOutcome::kTriangulated), "triangulated");
}

}  // namespace
}  // namespace usard::worldmodel
