#include <gtest/gtest.h>

#include "manual_clock.hpp"
#include "usard/hal/publisher.hpp"

namespace usard::hal {
namespace {

using testing::ManualClock;

TEST(SensorPublisher, StampsHeadersAndCountsOverflows) {
  ManualClock clock;
  Doorbell bell;
  SensorStream<ImuSample> stream(2, bell);
  DeviceHealth health;
  SensorPublisher<ImuSample> pub(DeviceId::fromString("imu0"), stream, health, clock, 100.0);
  std::stop_source stop;
  for (int i = 0; i < 5; ++i) {
    clock.set(timeFromNanos(i * 10'000'000));
    pub.publish(timeFromNanos(i * 10'000'000), 1000 + i, stop.get_token());
  }
  EXPECT_EQ(health.samples.load(), 5U) << "the device delivered five, whether or not they fit";
  EXPECT_EQ(health.overflows.load(), 3U) << "a full FIFO loses the newest sample, counted";
  EXPECT_EQ(health.state.load(), DeviceState::kStreaming) << "a lagging consumer is not a stalled device";
  EXPECT_EQ(toNanos(timeFromNanos(health.last_sample_arrival_ns.load())), 40'000'000)
      << "the last delivery counts as an arrival even though it overflowed";
  ImuSample s;
  ASSERT_TRUE(stream.ring.tryPop(s));
  EXPECT_EQ(s.header.sequence, 0U);
  EXPECT_EQ(s.header.device.view(), "imu0");
  EXPECT_EQ(s.header.device_time_ns, 1000);
  ASSERT_TRUE(stream.ring.tryPop(s));
  EXPECT_EQ(s.header.sequence, 1U);
  // The next sample that gets through reports the losses in its header.
  pub.publish(timeFromNanos(60'000'000), 0, stop.get_token());
  ASSERT_TRUE(stream.ring.tryPop(s));
  EXPECT_EQ(s.header.sequence, 5U) << "sequence numbers count every sample, lost ones included";
  EXPECT_EQ(s.header.drop_count, 3U);
}

TEST(SensorPublisher, MeasuresTheArrivalRateOnTheDaemonClock) {
  ManualClock clock;
  Doorbell bell;
  SensorStream<LaserScan> stream(1024, bell);
  DeviceHealth health;
  SensorPublisher<LaserScan> pub(DeviceId::fromString("laser0"), stream, health, clock, 40.0);
  std::stop_source stop;
  for (int i = 0; i < 80; ++i) {
    clock.set(timeFromNanos(i * 25'000'000LL));
    pub.publish(clock.now(), 0, stop.get_token());
  }
  EXPECT_NEAR(health.rate_hz.load(), 40.0, 0.01);
  EXPECT_EQ(health.state.load(), DeviceState::kStreaming);
}

TEST(SensorPublisher, WatermarkAndFinishReachTheConsumer) {
  ManualClock clock;
  Doorbell bell;
  SensorStream<WheelEncoderSample> stream(4, bell);
  DeviceHealth health;
  SensorPublisher<WheelEncoderSample> pub(DeviceId::fromString("w"), stream, health, clock, 50.0);
  const auto before = bell.ticket();
  pub.advanceWatermark(timeFromNanos(42));
  EXPECT_NE(bell.ticket(), before) << "the consumer is woken";
  EXPECT_EQ(stream.mergeView().watermark, timeFromNanos(42));
  EXPECT_FALSE(stream.mergeView().finished);
  pub.finish();
  EXPECT_TRUE(stream.mergeView().finished);
}

TEST(DeviceHealth, KeepsTheLastErrorText) {
  DeviceHealth h;
  h.noteError("checksum mismatch");
  h.noteError("timeout");
  EXPECT_EQ(h.errors.load(), 2U);
  EXPECT_EQ(h.lastError(), "timeout");
  h.noteError(std::string(500, 'x'));
  EXPECT_EQ(h.lastError().size(), 191U) << "truncated, not overflowed";
}

}  // namespace
}  // namespace usard::hal
