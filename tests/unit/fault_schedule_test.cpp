#include <gtest/gtest.h>

#include "usard/core/fault_schedule.hpp"

namespace usard {
namespace {

Duration secondsSpan(double s) {
  return durationFromSeconds(s);
}

TEST(FaultSchedule, FixedWindows) {
  FaultSpec off;
  off.mode = FaultMode::kOff;
  off.at_s = 10.0;
  off.duration_s = 2.0;
  FaultSpec slow;
  slow.mode = FaultMode::kSlow;
  slow.at_s = 1.0;
  slow.duration_s = 1.0;
  const FaultSchedule s({off, slow}, 1, secondsSpan(100));
  ASSERT_EQ(s.windows().size(), 2U);
  EXPECT_EQ(s.windows()[0].mode, FaultMode::kSlow) << "sorted by start";
  EXPECT_EQ(s.activeAt(secondsSpan(0.5)), nullptr);
  ASSERT_NE(s.activeAt(secondsSpan(1.5)), nullptr);
  EXPECT_EQ(s.activeAt(secondsSpan(1.5))->mode, FaultMode::kSlow);
  EXPECT_EQ(s.activeAt(secondsSpan(2.0)), nullptr) << "the end is exclusive";
  ASSERT_NE(s.activeAt(secondsSpan(11.9)), nullptr);
  EXPECT_EQ(s.activeAt(secondsSpan(11.9))->mode, FaultMode::kOff);
  EXPECT_EQ(s.activeAt(secondsSpan(12.1)), nullptr);
}

TEST(FaultSchedule, RandomFaultsFollowTheRateAndTheSeed) {
  FaultSpec random;
  random.mode = FaultMode::kIntermittent;
  random.per_hour = 60.0;
  random.duration_s = 1.0;
  const FaultSchedule a({random}, 7, std::chrono::hours(10));
  const FaultSchedule b({random}, 7, std::chrono::hours(10));
  const FaultSchedule c({random}, 8, std::chrono::hours(10));
  EXPECT_NEAR(static_cast<double>(a.windows().size()), 600.0, 75.0) << "about 60 an hour for 10 hours";
  ASSERT_EQ(a.windows().size(), b.windows().size());
  for (std::size_t i = 0; i < a.windows().size(); ++i) EXPECT_EQ(a.windows()[i].start, b.windows()[i].start);
  EXPECT_NE(a.windows().front().start, c.windows().front().start);
  for (std::size_t i = 1; i < a.windows().size(); ++i) {
    EXPECT_GE(a.windows()[i].start, a.windows()[i - 1].end) << "random faults of one spec do not overlap";
  }
}

TEST(FaultSchedule, ModeNames) {
  for (const FaultMode m : {FaultMode::kOff, FaultMode::kStuck, FaultMode::kGarbage, FaultMode::kSlow,
                            FaultMode::kDelayed, FaultMode::kIntermittent}) {
    EXPECT_EQ(faultModeFromString(toString(m)), m);
  }
  EXPECT_FALSE(faultModeFromString("wobbly").has_value());
}

}  // namespace
}  // namespace usard
