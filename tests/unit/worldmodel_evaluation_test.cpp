// The full-system rule that usar-eval victims scores a mission with.

#include <gtest/gtest.h>

#include "usard/core/worldmodel/evaluation.hpp"

namespace usard::worldmodel {
namespace {

TEST(ObjectEvaluation, RanksByConfidenceCountsEachObjectOnceAndComputesTheVocAveragePrecision) {
  const std::vector<TruthObject> truth{{"v1", {0, 0, 0.3}}, {"v2", {10, 0, 0.3}}, {"v3", {0, 10, 0.3}}};
  // By rank: a hit on v1, a second estimate of v1 (a false positive), one
  // far from everything, a hit on v2 0.8 m away (and 1.5 m up: only the
  // floor-plane distance counts).
  const std::vector<ScoredEstimate> estimates{
      {4, {10.8, 0, 1.8}, 0.6}, {1, {0.2, 0.1, 1.0}, 0.9}, {3, {5, 5, 0.5}, 0.7}, {2, {-0.3, 0.0, 0.5}, 0.8}};
  const ObjectEvaluation e = evaluateObjects(estimates, truth);
  EXPECT_EQ(e.rank_order, (std::vector<std::size_t>{1, 3, 2, 0}));
  EXPECT_EQ(e.found, (std::vector<int>{0, -1, -1, 1}));
  EXPECT_NEAR(e.max_recall, 2.0 / 3.0, 1e-12);
  // Precision 1, 1/2, 1/3, 1/2 at recall 1/3, 1/3, 1/3, 2/3; its envelope
  // is 1 up to 1/3 and 1/2 up to 2/3: AP = 1/3 + 1/6.
  EXPECT_NEAR(e.average_precision, 0.5, 1e-12);
  EXPECT_EQ(e.found_by, (std::vector<int>{1, 0, -1}));
  EXPECT_NEAR(e.error_m[0], std::hypot(0.2, 0.1), 1e-12);
  EXPECT_NEAR(e.error_m[1], 0.8, 1e-12);
  EXPECT_TRUE(std::isnan(e.error_m[2]));
  const OperatingPoint op = operatingPoint(e, estimates, 0.75);
  EXPECT_EQ(op.shown, 2U);
  EXPECT_EQ(op.true_positives, 1U);
  EXPECT_NEAR(op.precision, 0.5, 1e-12);
  EXPECT_NEAR(op.recall, 1.0 / 3.0, 1e-12);
}

TEST(ObjectEvaluation, AnEstimateBetweenTwoObjectsFindsTheNearestOneNotFoundYet) {
  const std::vector<TruthObject> truth{{"a", {0, 0, 0}}, {"b", {1.2, 0, 0}}};
  const std::vector<ScoredEstimate> estimates{{1, {0.1, 0, 0}, 0.9}, {2, {0.5, 0, 0}, 0.8}};
  const ObjectEvaluation e = evaluateObjects(estimates, truth);
  EXPECT_EQ(e.found, (std::vector<int>{0, 1})) << "a is taken: the second estimate finds b, 0.7 m away";
  EXPECT_NEAR(e.average_precision, 1.0, 1e-12);
  ObjectEvaluationOptions strict;
  strict.radius_m = 0.5;
  EXPECT_EQ(evaluateObjects(estimates, truth, strict).found, (std::vector<int>{0, -1}));
}

TEST(ObjectEvaluation, NoEstimatesOrNoTruthScoreZeroWithoutDividingByZero) {
  const ObjectEvaluation none = evaluateObjects({}, {{"v", {0, 0, 0}}});
  EXPECT_EQ(none.average_precision, 0.0);
  EXPECT_EQ(none.max_recall, 0.0);
  const ObjectEvaluation empty = evaluateObjects({{1, {0, 0, 0}, 0.5}}, {});
  EXPECT_EQ(empty.average_precision, 0.0);
  EXPECT_EQ(empty.found, (std::vector<int>{-1}));
  EXPECT_EQ(operatingPoint(empty, {{1, {0, 0, 0}, 0.5}}, 0.4).precision, 0.0);
}

}  // namespace
}  // namespace usard::worldmodel
