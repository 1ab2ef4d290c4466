#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "usard/core/detection/platt.hpp"

namespace usard::detection {
namespace {

// Scores drawn with labels from a known sigmoid: the fit finds it again.
TEST(PlattFit, RecoversTheSigmoidThatDrewTheLabels) {
  for (const auto& [a, b] : {std::pair{-1.5, 0.4}, std::pair{-0.3, -1.0}, std::pair{-4.0, 2.0}}) {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> score(0.0, 2.0);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<double> scores;
    std::vector<std::uint8_t> labels;
    for (int i = 0; i < 40000; ++i) {
      const double f = score(rng);
      scores.push_back(f);
      labels.push_back(u(rng) < 1.0 / (1.0 + std::exp(a * f + b)) ? 1 : 0);
    }
    const auto fit = fitPlatt(scores, labels);
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_NEAR(fit->calibration.a, a, 0.05 * std::fabs(a) + 0.02) << "a for " << a << ", " << b;
    EXPECT_NEAR(fit->calibration.b, b, 0.05) << "b for " << a << ", " << b;
    EXPECT_LT(fit->iterations, 30);
    // Calibrated: the mean probability equals the share of positives.
    double mean = 0, share = 0;
    for (std::size_t i = 0; i < scores.size(); ++i) {
      mean += fit->calibration.probability(scores[i]);
      share += labels[i];
    }
    const auto n = static_cast<double>(scores.size());
    EXPECT_NEAR(mean / n, share / n, 2e-3);
  }
}

// Platt's targets keep a perfectly separated set finite, and the side of
// the scores that holds the objects gets the high probabilities.
TEST(PlattFit, SeparableScoresGiveAFiniteFitThatRanksObjectsHigher) {
  const std::vector<double> scores = {-3, -2.5, -2, -1.2, -0.8, 0.7, 1.1, 1.9, 2.4, 3.3};
  const std::vector<std::uint8_t> labels = {0, 0, 0, 0, 0, 1, 1, 1, 1, 1};
  const auto fit = fitPlatt(scores, labels);
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_TRUE(std::isfinite(fit->calibration.a));
  EXPECT_TRUE(std::isfinite(fit->calibration.b));
  EXPECT_LT(fit->calibration.a, 0.0) << "higher scores, higher probability";
  EXPECT_GT(fit->calibration.probability(3.3), 0.8);
  EXPECT_LT(fit->calibration.probability(-3.0), 0.2);
  // At the optimum the probabilities sum to the targets, (5+1)/(5+2) five
  // times and 1/(5+2) five times: a mean of one half.
  double mean = 0;
  for (const double f : scores) mean += fit->calibration.probability(f) / 10.0;
  EXPECT_NEAR(mean, 0.5, 1e-5);
  EXPECT_GT(fit->calibration.a, -20.0) << "the targets keep the slope moderate";
}

TEST(PlattFit, BadInputIsAClearError) {
  const std::vector<double> scores = {0.1, 0.2, 0.3};
  const std::vector<std::uint8_t> one_label = {1, 1, 1};
  auto fit = fitPlatt(scores, one_label);
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message.find("both labels"), std::string::npos) << fit.error().message;
  fit = fitPlatt(scores, std::vector<std::uint8_t>{1, 0});
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message.find("3 scores but 2 labels"), std::string::npos) << fit.error().message;
  const std::vector<double> with_nan = {0.1, std::numeric_limits<double>::quiet_NaN(), 0.3};
  fit = fitPlatt(with_nan, std::vector<std::uint8_t>{1, 0, 1});
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message.find("not finite"), std::string::npos) << fit.error().message;
  EXPECT_FALSE(fitPlatt({}, {}));
}

}  // namespace
}  // namespace usard::detection
