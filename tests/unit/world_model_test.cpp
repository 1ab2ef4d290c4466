#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "usard/core/worldmodel/world_model.hpp"

namespace usard::worldmodel {
namespace {

/// A map with one straight wall x = wall_x (or none).
class WallMap final : public MapQuery {
 public:
  explicit WallMap(std::optional<double> wall_x) : wall_x_(wall_x) {}
  std::optional<double> firstOccupied(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                                      double max_m) const noexcept override {
    if (!wall_x_) return std::nullopt;
    const Eigen::Vector2d d = (to - from).normalized();
    if (std::abs(d.x()) < 1e-9) return std::nullopt;
    const double t = (*wall_x_ - from.x()) / d.x();
    if (t < 0.0 || t > max_m) return std::nullopt;
    return t;
  }

 private:
  std::optional<double> wall_x_;
};

SensorMount camera() {
  SensorMount m;
  m.z_m = 0.5;
  return m;
}

/// The robot at the origin facing +x, its pose known to 1 cm and 0.5 deg.
Frame frameAt(double t, std::span<const Hypothesis> hyps, Sensor sensor = Sensor::kVisual) {
  Frame f;
  f.sensor = sensor;
  f.time_s = t;
  f.robot.pose = {0.0, 0.0, 0.0};
  f.robot.covariance = Eigen::Vector3d(1e-4, 1e-4, std::pow(0.5 * std::numbers::pi / 180, 2)).asDiagonal();
  f.mount = camera();
  f.frustum = {0.6, 0.45, 0.3, 6.0};
  f.detects = {true, false};
  f.hypotheses = hyps;
  return f;
}

Eigen::Matrix3d measurementCovariance(double sigma_d, double sigma_angle) {
  return Eigen::Vector3d(sigma_d * sigma_d, sigma_angle * sigma_angle, sigma_angle * sigma_angle).asDiagonal();
}

/// A hypothesis of a victim at `p` (map frame) seen from frameAt()'s pose.
Hypothesis victimAt(const Eigen::Vector3d& p, double score, DistanceSource source = DistanceSource::kLaser) {
  const SensorView view({0.0, 0.0, 0.0}, camera());
  Hypothesis h;
  h.z = view.project(p);
  h.covariance = measurementCovariance(0.1, 0.02);
  h.distance_source = source;
  h.score = score;
  return h;
}

TEST(WorldModel, AHypothesisCreatesAnObjectWithPiLambdaAndRepeatedHitsFollowEquationEight) {
  WorldModel model({});
  std::vector<HypothesisResult> results(1);
  const Eigen::Vector3d victim(3.0, 0.5, 0.4);
  std::vector<Hypothesis> hyps{victimAt(victim, 0.5)};
  model.update(frameAt(0.0, hyps), nullptr, results);
  ASSERT_EQ(results[0].outcome, HypothesisOutcome::kCreated);
  ASSERT_EQ(model.objects().size(), 1U);
  const WorldObject& o = model.objects()[0];
  EXPECT_TRUE(o.position.isApprox(victim, 1e-9));
  EXPECT_DOUBLE_EQ(results[0].lambda, 0.5) << "s * phi * psi with phi = psi = 1";
  EXPECT_DOUBLE_EQ(o.confidence, 0.5);
  EXPECT_EQ(o.state, ObjectState::kPending);
  // pi <- pi + lambda (1 - pi): 0.5 -> 0.75 -> 0.875.
  model.update(frameAt(0.1, hyps), nullptr, results);
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kUpdated);
  EXPECT_EQ(results[0].object_id, o.id);
  EXPECT_DOUBLE_EQ(model.objects()[0].confidence, 0.75);
  model.update(frameAt(0.2, hyps), nullptr, results);
  EXPECT_DOUBLE_EQ(model.objects()[0].confidence, 0.875);
  EXPECT_EQ(model.objects()[0].state, ObjectState::kActive) << "past the 0.8 threshold";
  EXPECT_EQ(model.objects()[0].hits[0], 3U);
}

TEST(WorldModel, TheConfidenceWeightedGainInJosephFormOnHandComputedValues) {
  // One scalar direction: the object straight ahead, measured 0.2 m
  // farther. With P = diag(0.04), R_d = 0.01 and lambda = 0.5, the distance
  // gain is 0.5 * 0.04 / (0.04 + 0.01 + robot terms).
  WorldModelOptions options;
  WorldModel model(options);
  WorldObject o;
  o.id = 7;
  o.position = {3.0, 0.0, 0.5};  // at the camera's height: elevation 0
  o.covariance = Eigen::Matrix3d::Identity() * 0.04;
  o.confidence = 0.5;
  model.restore(o);
  Frame f = frameAt(1.0, {});
  f.robot.covariance.setZero();  // a pose known exactly: the hand computation needs no robot terms
  Hypothesis h;
  h.z = {3.2, 0.0, 0.0};
  h.covariance = measurementCovariance(0.1, 0.02);
  h.distance_source = DistanceSource::kLaser;
  h.score = 0.5;
  std::vector<Hypothesis> hyps{h};
  f.hypotheses = hyps;
  std::vector<HypothesisResult> results(1);
  model.update(f, nullptr, results);
  ASSERT_EQ(results[0].outcome, HypothesisOutcome::kUpdated);
  const double k = 0.5 * 0.04 / (0.04 + 0.01);
  const WorldObject& u = model.objects()[0];
  EXPECT_NEAR(u.position.x(), 3.0 + k * 0.2, 1e-9);
  EXPECT_NEAR(u.position.y(), 0.0, 1e-9);
  // Joseph form: (1 - k)^2 P + k^2 R.
  EXPECT_NEAR(u.covariance(0, 0), (1 - k) * (1 - k) * 0.04 + k * k * 0.01, 1e-9);
  EXPECT_NEAR(u.confidence, 0.75, 1e-12);
  EXPECT_NEAR(results[0].mahalanobis2, 0.04 / 0.05, 1e-9);
}

TEST(WorldModel, ThousandsOfUpdatesKeepTheCovarianceSymmetricPositiveDefinite) {
  WorldModel model({});
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d victim(2.5, -0.7, 0.3);
  std::vector<HypothesisResult> results(1);
  for (int i = 0; i < 3000; ++i) {
    Hypothesis h = victimAt(victim, 0.3 + 0.6 * std::abs(std::sin(i)));
    h.z += Eigen::Vector3d(0.1 * n(rng), 0.02 * n(rng), 0.02 * n(rng));
    if (i % 3 == 0) h.distance_source = DistanceSource::kNone;  // bearing-only updates too
    std::vector<Hypothesis> hyps{h};
    model.update(frameAt(0.05 * i, hyps), nullptr, results);
  }
  ASSERT_EQ(model.objects().size(), 1U);
  const Eigen::Matrix3d& p = model.objects()[0].covariance;
  EXPECT_TRUE(p.isApprox(p.transpose(), 1e-12));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(p);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  EXPECT_LT((model.objects()[0].position - victim).norm(), 0.1);
}

TEST(WorldModel, TheGateAcceptsAboutNinetyNinePercentOfTrueReobservations) {
  // Objects whose estimate is off by exactly what their covariance says,
  // and measurements off by exactly R: the chi-square gate (3 dof, 99%)
  // accepts about 99% of them, hector's fixed 1.0 would take 20%.
  std::mt19937 rng(17);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Matrix3d p = Eigen::Vector3d(0.04, 0.02, 0.01).asDiagonal();
  const Eigen::Matrix3d lp = p.llt().matrixL();
  const Eigen::Matrix3d r = measurementCovariance(0.15, 0.03);
  const Eigen::Matrix3d lr = r.llt().matrixL();
  int accepted = 0;
  constexpr int kTrials = 4000;
  for (int i = 0; i < kTrials; ++i) {
    WorldModel model({});
    const Eigen::Vector3d truth(2.0 + 2.0 * std::abs(n(rng)), 0.5 * n(rng), 0.3);
    WorldObject o;
    o.id = 1;
    o.position = truth + lp * Eigen::Vector3d(n(rng), n(rng), n(rng));
    o.covariance = p;
    o.confidence = 0.5;
    model.restore(o);
    Frame f = frameAt(1.0, {});
    f.robot.covariance.setZero();
    Hypothesis h;
    h.z = SensorView({0, 0, 0}, camera()).project(truth) + lr * Eigen::Vector3d(n(rng), n(rng), n(rng));
    h.covariance = r;
    h.distance_source = DistanceSource::kLaser;
    h.score = 0.9;
    std::vector<Hypothesis> hyps{h};
    f.hypotheses = hyps;
    std::vector<HypothesisResult> results(1);
    model.update(f, nullptr, results);
    if (results[0].outcome == HypothesisOutcome::kUpdated) ++accepted;
  }
  const double rate = static_cast<double>(accepted) / kTrials;
  EXPECT_GT(rate, 0.975);
  EXPECT_LT(rate, 0.997);
}

TEST(WorldModel, FarHypothesesStartObjectsOfTheirOwnAndClassesNeverMix) {
  WorldModel model({});
  std::vector<Hypothesis> hyps{victimAt({3, 1, 0.4}, 0.6), victimAt({3, -1, 0.4}, 0.6)};
  hyps[1].object_class = ObjectClass::kHazmat;
  hyps[1].label = 2;
  hyps[1].label_confidence = 0.8;
  std::vector<HypothesisResult> results(2);
  model.update(frameAt(0.0, hyps), nullptr, results);
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kCreated);
  EXPECT_EQ(results[1].outcome, HypothesisOutcome::kCreated);
  hyps[1].object_class = ObjectClass::kVictim;  // a victim where a sign is: not the sign
  model.update(frameAt(0.1, hyps), nullptr, results);
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kUpdated);
  EXPECT_EQ(results[1].outcome, HypothesisOutcome::kCreated);
  ASSERT_EQ(model.objects().size(), 3U);
  EXPECT_EQ(model.objects()[1].bestLabel(), 2);
}

TEST(WorldModel, NegativeEvidenceFollowsEquationNineAndSkipsHiddenUnseenAndOutOfViewObjects) {
  WorldModelOptions options;
  options.sensors[0].miss_probability = 0.6;
  options.sensors[0].min_unseen_s = 0.5;
  WorldModel model(options);
  const auto add = [&](std::uint32_t id, Eigen::Vector3d p) {
    WorldObject o;
    o.id = id;
    o.position = p;
    o.covariance = Eigen::Matrix3d::Identity() * 0.01;
    o.confidence = 0.5;
    o.last_seen_s = {0.0, 0.0};
    model.restore(o);
  };
  add(1, {3.0, 0.0, 0.5});   // in view
  add(2, {3.0, 3.0, 0.5});   // 45 deg to the left: outside the 0.6 rad half field of view
  add(3, {8.0, 0.0, 0.5});   // beyond the detector's 6 m
  add(4, {-2.0, 0.0, 0.5});  // behind the camera
  std::vector<HypothesisResult> results;
  model.update(frameAt(0.3, {}), nullptr, results);
  EXPECT_DOUBLE_EQ(model.find(1)->confidence, 0.5) << "seen 0.3 s ago: too recently to count against it";
  model.update(frameAt(1.0, {}), nullptr, results);
  const double expected = 0.6 * 0.5 / (0.6 * 0.5 + 0.5);
  EXPECT_DOUBLE_EQ(model.find(1)->confidence, expected);
  EXPECT_EQ(model.find(1)->misses[0], 1U);
  EXPECT_DOUBLE_EQ(model.find(2)->confidence, 0.5);
  EXPECT_DOUBLE_EQ(model.find(3)->confidence, 0.5);
  EXPECT_DOUBLE_EQ(model.find(4)->confidence, 0.5);
  // A wall at x = 2 m hides object 1 (3 m away): no evidence against it.
  const WallMap wall(2.0);
  model.update(frameAt(2.0, {}), &wall, results);
  EXPECT_DOUBLE_EQ(model.find(1)->confidence, expected);
  // A wall behind it (x = 3.1 m) hides nothing.
  const WallMap behind(3.1);
  model.update(frameAt(3.0, {}), &behind, results);
  EXPECT_LT(model.find(1)->confidence, expected);
  // The thermal camera's frames say nothing about the visual detector's misses.
  const double before = model.find(1)->confidence;
  model.update(frameAt(4.0, {}, Sensor::kThermal), nullptr, results);
  EXPECT_LT(model.find(1)->confidence, before) << "the thermal detector looks for victims too";
  EXPECT_EQ(model.find(1)->misses[1], 1U);
}

TEST(WorldModel, PhiPenalisesAHypothesisTheMapPutsBehindAWallAndPsiAnImplausibleHeight) {
  WorldModel model({});
  const WallMap wall(2.0);
  std::vector<Hypothesis> hyps{victimAt({4.0, 0.0, 0.5}, 0.8, DistanceSource::kBoxPrior),
                               victimAt({1.5, 0.0, 3.5}, 0.8, DistanceSource::kLaser)};
  std::vector<HypothesisResult> results(2);
  model.update(frameAt(0.0, hyps), &wall, results);
  EXPECT_NEAR(results[0].phi, std::exp(-0.5 * 4.0 / 0.25), 1e-9) << "2 m behind the wall, sigma 0.5 m";
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kLowWeight);
  EXPECT_NEAR(results[1].psi, std::exp(-0.5 * 1.7 * 1.7 / 0.04), 1e-9) << "3.5 m up: 1.7 m above the band";
  EXPECT_EQ(results[1].outcome, HypothesisOutcome::kLowWeight);
  EXPECT_TRUE(model.objects().empty());
}

TEST(WorldModel, BadHypothesesAreRefusedAndOneBearingAloneCreatesNothing) {
  WorldModel model({});
  std::vector<Hypothesis> hyps{victimAt({3, 0, 0.5}, std::nan("")), victimAt({3, 0, 0.5}, 0.7),
                               victimAt({3, 0, 0.5}, 0.7)};
  hyps[1].z[kBearing] = std::numeric_limits<double>::infinity();
  hyps[2].distance_source = DistanceSource::kNone;
  std::vector<HypothesisResult> results(3);
  model.update(frameAt(0.0, hyps), nullptr, results);
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kInvalid);
  EXPECT_EQ(results[1].outcome, HypothesisOutcome::kInvalid);
  EXPECT_EQ(results[2].outcome, HypothesisOutcome::kNoDistance);
  EXPECT_TRUE(model.objects().empty());
}

TEST(WorldModel, TheOperatorsVerdictFreezesAnObject) {
  WorldModel model({});
  std::vector<Hypothesis> hyps{victimAt({3, 0, 0.5}, 0.6)};
  std::vector<HypothesisResult> results(1);
  model.update(frameAt(0.0, hyps), nullptr, results);
  const std::uint32_t id = results[0].object_id;
  EXPECT_EQ(model.setVerdict(99, ObjectState::kConfirmed), WorldModel::VerdictResult::kUnknownId);
  EXPECT_EQ(model.setVerdict(id, ObjectState::kActive), WorldModel::VerdictResult::kNotAVerdict);
  EXPECT_EQ(model.setVerdict(id, ObjectState::kConfirmed), WorldModel::VerdictResult::kApplied);
  EXPECT_EQ(model.setVerdict(id, ObjectState::kDiscarded), WorldModel::VerdictResult::kFrozen);
  const Eigen::Vector3d before = model.find(id)->position;
  hyps[0].z[kDistance] += 0.3;
  model.update(frameAt(1.0, hyps), nullptr, results);
  EXPECT_EQ(results[0].outcome, HypothesisOutcome::kFrozen) << "associated, and no duplicate made";
  EXPECT_EQ(model.objects().size(), 1U);
  EXPECT_TRUE(model.find(id)->position.isApprox(before));
  EXPECT_DOUBLE_EQ(model.find(id)->confidence, 0.6);
  model.update(frameAt(5.0, {}), nullptr, results);
  EXPECT_DOUBLE_EQ(model.find(id)->confidence, 0.6) << "no negative evidence on a frozen object";
}

TEST(WorldModel, ConvergedObjectsOfOneClassMerge) {
  WorldModel model({});
  WorldObject a;
  a.id = 1;
  a.position = {3.0, 0.0, 0.5};
  a.covariance = Eigen::Matrix3d::Identity() * 0.05;
  a.confidence = 0.5;
  WorldObject b = a;
  b.id = 2;
  b.position = {3.0, 0.3, 0.5};
  model.restore(a);
  model.restore(b);
  std::vector<Hypothesis> hyps{victimAt({3.0, 0.15, 0.5}, 0.5)};
  std::vector<HypothesisResult> results(1);
  model.update(frameAt(1.0, hyps), nullptr, results);
  ASSERT_EQ(model.objects().size(), 1U);
  EXPECT_EQ(model.objects()[0].id, 1U) << "the older id stays";
  EXPECT_EQ(model.merges(), 1U);
  EXPECT_NEAR(model.objects()[0].position.y(), 0.15, 0.05);
  EXPECT_GT(model.objects()[0].confidence, 0.75);
}

TEST(WorldModel, ALoopClosureCorrectionMovesTheObjectsWithTheirNode) {
  WorldModel model({});
  std::vector<Hypothesis> hyps{victimAt({3, 1, 0.5}, 0.6)};
  Frame f = frameAt(0.0, hyps);
  f.anchor_node = 12;
  f.anchor_pose = {0.0, 0.0, 0.0};
  std::vector<HypothesisResult> results(1);
  model.update(f, nullptr, results);
  // The node moves by (0.5, -0.2) and turns by 0.1 rad.
  const Pose2D corrected{0.5, -0.2, 0.1};
  model.reanchor([&](std::int64_t node) -> std::optional<Pose2D> {
    if (node == 12) return corrected;
    return std::nullopt;
  });
  const Eigen::Vector3d p = model.objects()[0].position;
  EXPECT_NEAR(p.x(), 0.5 + std::cos(0.1) * 3 - std::sin(0.1) * 1, 1e-9);
  EXPECT_NEAR(p.y(), -0.2 + std::sin(0.1) * 3 + std::cos(0.1) * 1, 1e-9);
  EXPECT_NEAR(p.z(), 0.5, 1e-9);
}

}  // namespace
}  // namespace usard::worldmodel
