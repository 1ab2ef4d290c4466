// Scan matching: the interpolated gradient and the cost's linearisation
// against numerical differentiation, known offsets recovered, a covariance
// that reflects a featureless corridor, and the branch-and-bound search
// equal to brute force.

#include <gtest/gtest.h>

#include <Eigen/LU>

#include <cmath>
#include <numbers>
#include <optional>
#include <random>

#include "slam_test_world.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/scan_matcher.hpp"

namespace usard::slam {
namespace {

using testing::corridorWorld;
using testing::mapOf;
using testing::roomWorld;
using testing::scanFrom;

constexpr double kDeg = std::numbers::pi / 180.0;

/// A grid with distinct, asymmetric values in a 2x2 block.
LogOddsGrid asymmetricGrid() {
  LogOddsGridOptions o;
  o.resolution_m = 0.1;
  LogOddsGrid g(o);
  g.setLogOdds({0, 0}, -1.0F);
  g.setLogOdds({1, 0}, 2.0F);
  g.setLogOdds({0, 1}, 0.5F);
  g.setLogOdds({1, 1}, -3.0F);
  g.setLogOdds({2, 0}, 1.0F);
  g.setLogOdds({2, 1}, 0.0F);
  return g;
}

TEST(Interpolation, GradientMatchesNumericalDifferentiation) {
  const LogOddsGrid g = asymmetricGrid();
  const double h = 1e-6;
  for (const Eigen::Vector2d& c : {Eigen::Vector2d{0.3, 0.7}, Eigen::Vector2d{0.8, 0.2}, Eigen::Vector2d{1.4, 0.55}}) {
    const InterpolatedValue v = interpolate(g, c);
    const double du =
        (interpolate(g, c + Eigen::Vector2d{h, 0}).value - interpolate(g, c - Eigen::Vector2d{h, 0}).value) / (2 * h);
    const double dv =
        (interpolate(g, c + Eigen::Vector2d{0, h}).value - interpolate(g, c - Eigen::Vector2d{0, h}).value) / (2 * h);
    EXPECT_NEAR(v.gradient_per_cell.x(), du, 1e-6) << c.transpose();
    EXPECT_NEAR(v.gradient_per_cell.y(), dv, 1e-6) << c.transpose();
  }
}

TEST(Interpolation, HectorsSwappedWeightsWouldFailTheNumericalCheck) {
  const LogOddsGrid g = asymmetricGrid();
  const Eigen::Vector2d c{0.3, 0.7};
  const double m00 = g.probability({0, 0}), m10 = g.probability({1, 0});
  const double m01 = g.probability({0, 1}), m11 = g.probability({1, 1});
  // hector_mapping's dM/du: the u fraction weights the rows.
  const double hector_du = (1 - c.x()) * (m10 - m00) + c.x() * (m11 - m01);
  EXPECT_GT(std::fabs(hector_du - interpolate(g, c).gradient_per_cell.x()), 0.05)
      << "the test above distinguishes the two formulas";
}

TEST(Interpolation, ValuesAtCellSamplesAndOutsideTheGrid) {
  const LogOddsGrid g = asymmetricGrid();
  EXPECT_NEAR(interpolate(g, {1.0, 0.0}).value, g.probability({1, 0}), 1e-6);
  EXPECT_NEAR(interpolate(g, {0.0, 1.0}).value, g.probability({0, 1}), 1e-6);
  const InterpolatedValue outside = interpolate(g, {-40.0, 3.0});
  EXPECT_EQ(outside.value, 0.5);
  EXPECT_EQ(outside.gradient_per_cell, Eigen::Vector2d::Zero());
}

TEST(ScanMatcher, LinearizationIsHalfTheNumericalCostGradient) {
  const auto world = roomWorld();
  const LogOddsGrid g = mapOf(world, {{0, 0, 0}, {1.5, -1.0, 0.4}});
  const auto pts = scanFrom(world, {0.3, 0.2, 0.1});
  const Pose2D at{0.33, 0.17, 0.12};
  for (double robust : {0.0, 0.5}) {
    const Linearization l = linearize(g, pts, at, robust);
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      Pose2D plus = at, minus = at;
      (k == 0 ? plus.x : k == 1 ? plus.y : plus.yaw) += h;
      (k == 0 ? minus.x : k == 1 ? minus.y : minus.yaw) -= h;
      // With robust weights held fixed the cost is sum w r^2, so compare
      // against the unweighted cost only when weights are all one.
      if (robust > 0.0) continue;
      const double numeric = (linearize(g, pts, plus, 0.0).cost - linearize(g, pts, minus, 0.0).cost) / (2 * h);
      EXPECT_NEAR(-0.5 * numeric, l.gradient[k], 1e-4 * (1.0 + std::fabs(numeric))) << "component " << k;
    }
    EXPECT_TRUE(l.hessian.isApprox(l.hessian.transpose()));
    EXPECT_GT(l.hessian.determinant(), 0.0);
  }
}

struct Offset {
  double dx, dy, dyaw_deg;
};

class RecoversOffset : public ::testing::TestWithParam<Offset> {};

TEST_P(RecoversOffset, FromAWrongGuess) {
  const auto world = roomWorld();
  FrontEndOptions o;
  o.search_enabled = false;
  ScanMatchingFrontEnd fe(o);
  const Pose2D truth{0.4, -0.3, 0.2};
  (void)fe.addScan(scanFrom(world, {0, 0, 0}), Pose2D{0, 0, 0});
  const Offset off = GetParam();
  const Pose2D guess{truth.x + off.dx, truth.y + off.dy, truth.yaw + off.dyaw_deg * kDeg};
  const FrontEndResult r = fe.addScan(scanFrom(world, truth), guess);
  ASSERT_TRUE(r.matched);
  EXPECT_NEAR(r.pose.pose.x, truth.x, 0.01);
  EXPECT_NEAR(r.pose.pose.y, truth.y, 0.01);
  EXPECT_NEAR(r.pose.pose.yaw, truth.yaw, 0.2 * kDeg);
  EXPECT_GT(r.score, 0.7);
  // A real covariance: centimetre-level, positive definite, in metres.
  const Eigen::Matrix3d& c = r.pose.covariance;
  EXPECT_GT(c.determinant(), 0.0);
  EXPECT_LT(std::sqrt(c(0, 0)), 0.02);
  EXPECT_LT(std::sqrt(c(2, 2)), 0.5 * kDeg);
}

INSTANTIATE_TEST_SUITE_P(KnownOffsets, RecoversOffset,
                         ::testing::Values(Offset{0.10, 0.0, 0}, Offset{0.0, -0.12, 0}, Offset{0, 0, 4},
                                           Offset{0.15, -0.10, -5}, Offset{-0.2, 0.15, 3}));

TEST(ScanMatcher, ACorridorLeavesItsLengthUnobservableAndTheCovarianceSaysSo) {
  const auto world = corridorWorld();
  const LogOddsGrid g = mapOf(world, {{0, 0, 0}, {2, 0, 0}});
  const auto pts = scanFrom(world, {1.0, 0.1, 0.02});
  // 30 cm off along the corridor, where nothing can tell.
  const MatchResult m = matchScan(g, pts, {1.3, 0.1, 0.02}, {});
  ASSERT_TRUE(m.valid);
  EXPECT_NEAR(m.pose.x, 1.3, 0.05) << "no motion invented along the corridor";
  EXPECT_NEAR(m.pose.y, 0.1, 0.01);
  EXPECT_NEAR(m.pose.yaw, 0.02, 0.3 * kDeg);
  EXPECT_GT(m.hessian(1, 1), 10.0 * m.hessian(0, 0)) << "little information along the corridor";
  EXPECT_GT(m.covariance(0, 0), 10.0 * m.covariance(1, 1));
}

TEST(ScanMatcher, AMotionPriorBarelyMovesAMatchTheWallsDecideAndHoldsOneTheyDoNot) {
  const auto world = roomWorld();
  const LogOddsGrid room = mapOf(world, {{0, 0, 0}, {0.5, 0.2, 0.3}});
  const Pose2D truth{0.3, -0.2, 0.1};
  const auto pts = scanFrom(world, truth);
  const Pose2D guess{truth.x + 0.08, truth.y - 0.06, truth.yaw + 2 * kDeg};
  ScanMatcherOptions prior;
  prior.prior_translation_weight = 0.3;
  prior.prior_rotation_weight = 0.3;
  prior.prior_pose = guess;
  const MatchResult free = matchScan(room, pts, guess, {});
  const MatchResult held = matchScan(room, pts, guess, prior);
  ASSERT_TRUE(free.valid && held.valid);
  EXPECT_NEAR(held.pose.x, free.pose.x, 0.01);
  EXPECT_NEAR(held.pose.y, free.pose.y, 0.01);
  EXPECT_NEAR(held.pose.yaw, free.pose.yaw, 0.2 * kDeg);
  EXPECT_NEAR(held.pose.x, truth.x, 0.015);
  // The covariance is the map's alone (the EKF holds the prediction).
  EXPECT_NEAR(held.hessian(0, 0), free.hessian(0, 0), 0.05 * free.hessian(0, 0));
  // A prior far stronger than the walls keeps the prediction.
  prior.prior_translation_weight = 1000.0;
  prior.prior_rotation_weight = 1000.0;
  const MatchResult pinned = matchScan(room, pts, guess, prior);
  EXPECT_NEAR(pinned.pose.x, guess.x, 0.002);
  EXPECT_NEAR(pinned.pose.y, guess.y, 0.002);

  // Along a corridor the walls say nothing: started off the prediction, the
  // match comes back to it there, and the walls set the rest.
  const auto corridor = corridorWorld();
  const LogOddsGrid g = mapOf(corridor, {{0, 0, 0}, {2, 0, 0}});
  const auto along = scanFrom(corridor, {1.0, 0.1, 0.02});
  ScanMatcherOptions corridor_prior;
  corridor_prior.prior_translation_weight = 0.3;
  corridor_prior.prior_rotation_weight = 0.3;
  corridor_prior.prior_pose = Pose2D{1.1, 0.05, 0.02};
  const Pose2D start{1.3, 0.05, 0.02};
  const MatchResult unheld = matchScan(g, along, start, {});
  const MatchResult m = matchScan(g, along, start, corridor_prior);
  ASSERT_TRUE(m.valid && unheld.valid);
  EXPECT_LT(std::fabs(m.pose.x - 1.1), std::fabs(unheld.pose.x - 1.1) - 0.03)
      << "the prior pulls along the corridor: " << m.pose.x << " against " << unheld.pose.x << " without it";
  EXPECT_NEAR(m.pose.y, 0.1, 0.01) << "the walls set the offset across it";
  corridor_prior.prior_translation_weight = 3.0;
  const MatchResult firm = matchScan(g, along, start, corridor_prior);
  ASSERT_TRUE(firm.valid);
  EXPECT_NEAR(firm.pose.x, 1.1, 0.03) << "a firmer prior carries the corridor's length";
  EXPECT_NEAR(firm.pose.y, 0.1, 0.01) << "and the walls still set the offset across it";
}

TEST(FrontEnd, InAFeaturelessCorridorOdometryCarriesTheLengthAndTheMatchTheRest) {
  // 200 m long: its ends are out of range. The map is drawn from scans
  // every 0.5 m with dense beams, and the scan matched sees 5 m: there the
  // mapped walls are solid, so that neither their ends nor the gaps of
  // grazing beams tell anything along the corridor.
  const std::vector<testing::Segment> corridor{{{-100, -1}, {100, -1}}, {{-100, 1}, {100, 1}}};
  const auto short_scan = [&](const Pose2D& p) { return scanFrom(corridor, p, 1081, 1.5 * std::numbers::pi, 5.0); };
  FrontEndOptions o;
  o.search_enabled = false;
  o.degenerate_ratio = 0.05;
  ScanMatchingFrontEnd fe(o);
  for (int i = 0; i <= 20; ++i) {
    const Pose2D p{-10.0 + 0.5 * i, 0.0, 0.0};
    (void)fe.addScan(scanFrom(corridor, p, 4000, 1.5 * std::numbers::pi, 20.0), p);
  }
  const std::size_t before = fe.degenerateScans();
  // The odometry overshoots along the corridor and is off across it.
  const Pose2D truth{0.3, 0.1, 0.03};
  const Pose2D prediction{0.36, 0.18, 0.05};
  const FrontEndResult r = fe.addScan(short_scan(truth), prediction);
  ASSERT_TRUE(r.matched);
  EXPECT_TRUE(r.degenerate);
  EXPECT_EQ(fe.degenerateScans(), before + 1);
  EXPECT_NEAR(r.pose.pose.y, truth.y, 0.01) << "across the corridor the match corrects the odometry";
  EXPECT_NEAR(r.pose.pose.yaw, truth.yaw, 0.3 * kDeg);
  // Along it the odometry's pose stands (the weak direction is the
  // corridor's axis to within the yaw), with the odometry's uncertainty.
  EXPECT_NEAR(r.pose.pose.x, prediction.x, 0.01);
  const double step = std::hypot(prediction.x - 0.0, prediction.y - 0.0);  // from the last pose, (0, 0)
  const double sigma = o.degenerate_sigma_floor_m + o.degenerate_sigma_fraction * step;
  EXPECT_NEAR(r.pose.covariance(0, 0), sigma * sigma, 0.2 * sigma * sigma);
  EXPECT_GT(r.pose.covariance(0, 0), 25.0 * r.pose.covariance(1, 1));
  const TranslationObservability obs =
      translationObservability(matchScan(fe.map(), short_scan(truth), truth, {}).hessian);
  EXPECT_LT(obs.ratio(), 0.01);
  EXPECT_GT(std::fabs(obs.weak_direction.x()), 0.99);
}

TEST(FrontEnd, InARoomNoScanIsDegenerateAndTheMatchIsUnchanged) {
  const auto world = roomWorld();
  FrontEndOptions with;
  with.degenerate_ratio = 0.05;
  FrontEndOptions without;
  ScanMatchingFrontEnd a(with), b(without);
  const Pose2D start{0, 0, 0};
  (void)a.addScan(scanFrom(world, start), start);
  (void)b.addScan(scanFrom(world, start), start);
  for (int i = 1; i <= 10; ++i) {
    const Pose2D truth{0.15 * i, 0.05 * i, 0.03 * i};
    const Pose2D prediction{truth.x + 0.05, truth.y - 0.04, truth.yaw + 0.02};
    const FrontEndResult ra = a.addScan(scanFrom(world, truth), prediction);
    const FrontEndResult rb = b.addScan(scanFrom(world, truth), prediction);
    EXPECT_FALSE(ra.degenerate) << i;
    EXPECT_EQ(ra.pose.pose.x, rb.pose.pose.x);
    EXPECT_EQ(ra.pose.pose.y, rb.pose.pose.y);
    EXPECT_NEAR(ra.pose.pose.x, truth.x, 0.02);
  }
  EXPECT_EQ(a.degenerateScans(), 0U);
}

TEST(ScanMatcher, NothingToMatchAgainstIsReportedNotInvented) {
  LogOddsGridOptions o;
  LogOddsGrid empty(o);
  const auto pts = scanFrom(roomWorld(), {0, 0, 0});
  const MatchResult m = matchScan(empty, pts, {1, 2, 0.3}, {});
  EXPECT_FALSE(m.valid);
  EXPECT_EQ(m.pose.x, 1.0);
  // A scan of another place scores far below a scan of the right one.
  const LogOddsGrid corridor = mapOf(corridorWorld(), {{0, 0, 0}});
  const MatchResult wrong = matchScan(corridor, pts, {0, 0, 0}, {});
  const LogOddsGrid room = mapOf(roomWorld(), {{0.2, 0.1, 0.0}});
  const MatchResult right = matchScan(room, pts, {0.1, 0.0, 0.02}, {});
  EXPECT_LT(wrong.score, right.score - 0.2) << wrong.score << " vs " << right.score;
}

TEST(BranchAndBound, FindsTheBruteForceOptimum) {
  const auto world = roomWorld();
  const LogOddsGrid g = mapOf(world, {{0, 0, 0}, {2, 1, 1.0}, {-2, -1, -1.0}});
  const Pose2D truth{0.7, 0.4, 0.3};
  const auto pts = scanFrom(world, truth);
  BranchAndBoundOptions o;
  o.linear_window_m = 1.0;
  o.angular_window_rad = 10 * kDeg;
  o.min_score = 0.3;
  const BranchAndBoundMatcher bnb(g, o);
  const Pose2D guess{truth.x - 0.6, truth.y + 0.5, truth.yaw - 6 * kDeg};
  const auto found = bnb.match(pts, guess);
  ASSERT_TRUE(found.has_value());
  EXPECT_NEAR(found->pose.x, truth.x, 0.06);
  EXPECT_NEAR(found->pose.y, truth.y, 0.06);
  EXPECT_NEAR(found->pose.yaw, truth.yaw, 1.0 * kDeg);
  // Brute force over the same discretisation: no pose scores higher.
  o.depth = 1;
  const BranchAndBoundMatcher exhaustive(g, o);
  const auto brute = exhaustive.match(pts, guess);
  ASSERT_TRUE(brute.has_value());
  EXPECT_NEAR(found->score, brute->score, 1e-9);
  // Above the best score: nothing.
  o.depth = 7;
  o.min_score = std::min(1.0, found->score + 0.01);
  EXPECT_FALSE(BranchAndBoundMatcher(g, o).match(pts, guess).has_value());
}

TEST(BranchAndBound, APyramidOverTheSearchRegionFindsWhatTheWholeGridFinds) {
  const auto world = roomWorld();
  LogOddsGrid g = mapOf(world, {{0, 0, 0}, {2, 1, 1.0}, {-2, -1, -1.0}});
  BranchAndBoundOptions o;
  o.linear_window_m = 0.6;
  o.angular_window_rad = 0.45;
  o.depth = 6;
  o.min_score = 0.0;
  o.ambiguity_radius_m = 0.3;
  const BranchAndBoundMatcher whole(g, o);
  // One matcher rebuilt in place for every search, as the front end keeps it.
  std::optional<BranchAndBoundMatcher> local;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> offset(-0.5, 0.5), turn(-0.4, 0.4);
  int compared = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const Pose2D truth{offset(rng) * 3, offset(rng) * 2, turn(rng) * 4};
    const auto pts = scanFrom(world, truth);
    const Pose2D guess{truth.x + offset(rng), truth.y + offset(rng), truth.yaw + turn(rng)};
    const CellBox region = BranchAndBoundMatcher::searchRegion(g.resolution(), o, pts, guess);
    EXPECT_LT(region.width(), g.bounds().width() + 200);
    if (local) {
      local->rebuild(g, region);
    } else {
      local.emplace(g, o, region);
    }
    const auto a = whole.match(pts, guess);
    const auto b = local->match(pts, guess);
    ASSERT_EQ(a.has_value(), b.has_value());
    if (!a) continue;
    ++compared;
    EXPECT_EQ(a->pose.x, b->pose.x);
    EXPECT_EQ(a->pose.y, b->pose.y);
    EXPECT_EQ(a->pose.yaw, b->pose.yaw);
    EXPECT_EQ(a->score, b->score);
    EXPECT_EQ(a->runner_up_score, b->runner_up_score);
  }
  EXPECT_GE(compared, 10);
  // A region off the grid: every pose scores nothing, and nothing breaks.
  local->rebuild(g, {{100000, 100000}, {100010, 100010}});
  const auto nowhere = local->match(scanFrom(world, {0, 0, 0}), {0, 0, 0});
  ASSERT_TRUE(nowhere.has_value());
  EXPECT_EQ(nowhere->score, 0.0);
}

}  // namespace
}  // namespace usard::slam
