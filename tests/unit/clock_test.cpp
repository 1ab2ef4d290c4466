#include <gtest/gtest.h>

#include <thread>

#include "usard/hal/clock.hpp"
#include "usard/hal/doorbell.hpp"

namespace usard::hal {
namespace {

TEST(SimClock, FreeRunningTimeIsTheConsumersProgress) {
  SimClock clock(0.0);
  EXPECT_TRUE(clock.isFreeRunning());
  EXPECT_EQ(clock.now(), TimePoint{});
  clock.advanceTo(timeFromNanos(500));
  clock.advanceTo(timeFromNanos(100));  // never goes back
  EXPECT_EQ(clock.now(), timeFromNanos(500));
  std::stop_source stop;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(clock.sleepUntil(timeFromNanos(3'600'000'000'000LL), stop.get_token()));  // an hour: no waiting
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
}

TEST(SimClock, ScaledTimeRunsAtItsSpeed) {
  SimClock clock(10.0);
  EXPECT_FALSE(clock.isFreeRunning());
  std::stop_source stop;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(clock.sleepUntil(timeFromNanos(500'000'000), stop.get_token()));  // 0.5 s simulated = 50 ms
  const auto waited = std::chrono::steady_clock::now() - t0;
  EXPECT_GE(waited, std::chrono::milliseconds(40));
  EXPECT_GE(clock.now(), timeFromNanos(500'000'000));
}

TEST(Clock, SleepEndsEarlyOnStop) {
  MonotonicClock clock;
  std::stop_source stop;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    stop.request_stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(clock.sleepUntil(clock.now() + std::chrono::seconds(10), stop.get_token()));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  stopper.join();
}

TEST(Doorbell, RingWakesAWaiter) {
  Doorbell bell;
  const auto ticket = bell.ticket();
  std::thread ringer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    bell.ring();
  });
  const auto t0 = std::chrono::steady_clock::now();
  bell.waitFor(ticket, std::chrono::seconds(10));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  ringer.join();
}

TEST(Doorbell, ARingBeforeTheWaitIsNotLost) {
  Doorbell bell;
  const auto ticket = bell.ticket();
  bell.ring();
  const auto t0 = std::chrono::steady_clock::now();
  bell.waitFor(ticket, std::chrono::seconds(10));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(500));
}

}  // namespace
}  // namespace usard::hal
