#include <gtest/gtest.h>

#include "usard/core/rate_estimator.hpp"

namespace usard {
namespace {

TimePoint sec(double s) {
  return TimePoint{durationFromSeconds(s)};
}

TEST(RateEstimator, MeasuresARegularRate) {
  RateEstimator r(std::chrono::seconds(2), 256);
  for (int i = 0; i < 100; ++i) r.addEvent(sec(i * 0.025));  // 40 Hz
  EXPECT_NEAR(r.rateHz(sec(99 * 0.025)), 40.0, 1e-6);
}

TEST(RateEstimator, ZeroWithFewerThanTwoEvents) {
  RateEstimator r(std::chrono::seconds(2), 16);
  EXPECT_EQ(r.rateHz(sec(0)), 0.0);
  r.addEvent(sec(1));
  EXPECT_EQ(r.rateHz(sec(1)), 0.0);
}

TEST(RateEstimator, DropsToZeroWhenTheStreamGoesSilent) {
  RateEstimator r(std::chrono::seconds(2), 64);
  for (int i = 0; i < 20; ++i) r.addEvent(sec(i * 0.1));
  EXPECT_NEAR(r.rateHz(sec(2.0)), 10.0, 1e-6);
  EXPECT_EQ(r.rateHz(sec(10.0)), 0.0);
}

TEST(RateEstimator, UsesOnlyTheWindow) {
  RateEstimator r(std::chrono::seconds(1), 512);
  for (int i = 0; i < 100; ++i) r.addEvent(sec(i * 0.1));          // 10 Hz for 10 s
  for (int i = 1; i <= 100; ++i) r.addEvent(sec(9.9 + i * 0.01));  // then 100 Hz for 1 s
  EXPECT_NEAR(r.rateHz(sec(10.9)), 100.0, 2.0);
}

TEST(RateEstimator, SurvivesMoreEventsThanItStores) {
  RateEstimator r(std::chrono::seconds(10), 8);  // far too small for the window
  for (int i = 0; i < 1000; ++i) r.addEvent(sec(i * 0.01));
  EXPECT_NEAR(r.rateHz(sec(9.99)), 100.0, 1e-6);  // measured over the 8 it has
}

}  // namespace
}  // namespace usard
