#include <gtest/gtest.h>

#include <cstring>
#include <set>

#include "usard/hal/frame_exchange.hpp"

namespace usard::hal {
namespace {

FrameRef frameFor(std::uint32_t buffer, std::int64_t stamp_ns) {
  FrameRef f;
  f.buffer = buffer;
  f.header.sample_time = timeFromNanos(stamp_ns);
  return f;
}

TEST(FrameExchange, PixelsTravelWithTheFrame) {
  Doorbell bell;
  FrameExchange ex(2, 16, bell);
  const auto b = ex.acquire();
  ASSERT_TRUE(b);
  std::memset(ex.writablePixels(*b), 0xAB, 16);
  ex.publish(frameFor(*b, 1));
  FrameRef got;
  ASSERT_TRUE(ex.tryPop(got));
  EXPECT_EQ(got.buffer, *b);
  EXPECT_EQ(static_cast<unsigned char>(ex.pixels(got.buffer)[15]), 0xABU);
  ex.release(got.buffer);
}

TEST(FrameExchange, KeepsTheNewestAndNeverRunsOutOfBuffers) {
  Doorbell bell;
  FrameExchange ex(2, 8, bell);
  // A consumer that holds one frame while the producer publishes many more.
  auto first = ex.acquire();
  ASSERT_TRUE(first);
  ex.publish(frameFor(*first, 0));
  FrameRef held;
  ASSERT_TRUE(ex.tryPop(held));
  int drops = 0;
  for (int i = 1; i <= 50; ++i) {
    const auto b = ex.acquire();
    ASSERT_TRUE(b) << "the pool must always have a buffer for the producer (frame " << i << ")";
    ASSERT_NE(*b, held.buffer) << "the producer must not reuse the buffer the consumer holds";
    if (ex.publish(frameFor(*b, i))) ++drops;
  }
  EXPECT_EQ(drops, 48);
  EXPECT_EQ(ex.stats().overflows, 48U);
  ex.release(held.buffer);
  FrameRef a, b;
  ASSERT_TRUE(ex.tryPop(a));
  ASSERT_TRUE(ex.tryPop(b));
  EXPECT_EQ(a.header.sample_time, timeFromNanos(49));
  EXPECT_EQ(b.header.sample_time, timeFromNanos(50));
  EXPECT_NE(a.buffer, b.buffer);
}

TEST(FrameExchange, BuffersInFlightAreAllDistinct) {
  Doorbell bell;
  FrameExchange ex(3, 8, bell);
  std::set<std::uint32_t> in_flight;
  for (int i = 0; i < 3; ++i) {
    const auto b = ex.acquire();
    ASSERT_TRUE(b);
    EXPECT_TRUE(in_flight.insert(*b).second);
    ex.publish(frameFor(*b, i));
  }
  EXPECT_FALSE(ex.hasRoom());
}

}  // namespace
}  // namespace usard::hal
