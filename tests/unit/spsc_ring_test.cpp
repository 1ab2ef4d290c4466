#include <gtest/gtest.h>

#include <cstdint>
#include <thread>

#include "usard/core/spsc_ring.hpp"

namespace usard {
namespace {

TEST(SpscFifo, HoldsExactlyItsCapacity) {
  SpscFifo<int> ring(5);  // not a power of two: the logical capacity must still be 5
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(ring.tryPush(i));
  EXPECT_FALSE(ring.tryPush(99));
  EXPECT_EQ(ring.stats().size, 5U);
  EXPECT_EQ(ring.stats().capacity, 5U);
}

TEST(SpscFifo, RejectsNewestWhenFullAndCountsEachOverflow) {
  SpscFifo<int> ring(3);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(ring.tryPush(i));
  EXPECT_FALSE(ring.tryPush(3));
  EXPECT_FALSE(ring.tryPush(4));
  EXPECT_EQ(ring.stats().overflows, 2U);
  EXPECT_EQ(ring.stats().pushed, 3U);
  int out = -1;
  for (int i = 0; i < 3; ++i) {  // the oldest items survived, in order
    ASSERT_TRUE(ring.tryPop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(ring.tryPop(out));
}

TEST(SpscFifo, FrontPeeksWithoutRemoving) {
  SpscFifo<int> ring(2);
  EXPECT_EQ(ring.front(), nullptr);
  ASSERT_TRUE(ring.tryPush(7));
  ASSERT_NE(ring.front(), nullptr);
  EXPECT_EQ(*ring.front(), 7);
  EXPECT_EQ(*ring.front(), 7);
  ring.pop();
  EXPECT_EQ(ring.front(), nullptr);
}

TEST(SpscFifo, WrapsAroundManyTimes) {
  SpscFifo<std::uint64_t> ring(3);
  std::uint64_t out = 0;
  for (std::uint64_t i = 0; i < 1000; ++i) {
    ASSERT_TRUE(ring.tryPush(i));
    ASSERT_TRUE(ring.tryPop(out));
    ASSERT_EQ(out, i);
  }
  EXPECT_EQ(ring.stats().overflows, 0U);
}

TEST(SpscFifo, HasRoomTracksConsumer) {
  SpscFifo<int> ring(1);
  EXPECT_TRUE(ring.hasRoom());
  ASSERT_TRUE(ring.tryPush(1));
  EXPECT_FALSE(ring.hasRoom());
  int out = 0;
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_TRUE(ring.hasRoom());
  EXPECT_EQ(ring.stats().overflows, 0U) << "hasRoom() must not count overflows";
}

struct Frame {
  std::uint32_t buffer;
  std::uint64_t stamp;
  double extra[3];
};

TEST(SpscLatestRing, DropsOldestAndHandsItBack) {
  SpscLatestRing<Frame> ring(2);
  Frame dropped{};
  EXPECT_FALSE(ring.push({0, 100, {}}, &dropped));
  EXPECT_FALSE(ring.push({1, 200, {}}, &dropped));
  EXPECT_TRUE(ring.push({2, 300, {}}, &dropped));
  EXPECT_EQ(dropped.buffer, 0U);
  EXPECT_EQ(dropped.stamp, 100U);
  EXPECT_TRUE(ring.push({3, 400, {}}, &dropped));
  EXPECT_EQ(dropped.buffer, 1U);
  EXPECT_EQ(ring.stats().overflows, 2U);
  Frame out{};
  ASSERT_TRUE(ring.tryPop(out));  // the two newest remain, oldest first
  EXPECT_EQ(out.stamp, 300U);
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_EQ(out.stamp, 400U);
  EXPECT_FALSE(ring.tryPop(out));
}

TEST(SpscLatestRing, CapacityOneAlwaysHoldsTheNewest) {
  SpscLatestRing<Frame> ring(1);
  for (std::uint64_t i = 0; i < 10; ++i) ring.push({static_cast<std::uint32_t>(i), i, {}});
  Frame out{};
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_EQ(out.stamp, 9U);
  EXPECT_FALSE(ring.tryPop(out));
  EXPECT_EQ(ring.stats().overflows, 9U);
}

TEST(SpscLatestRing, CopiesPayloadsThatAreNotWordMultiples) {
  struct Odd {
    char bytes[13];
  };
  SpscLatestRing<Odd> ring(2);
  Odd in{};
  for (int i = 0; i < 13; ++i) in.bytes[i] = static_cast<char>('a' + i);
  ring.push(in);
  Odd out{};
  ASSERT_TRUE(ring.tryPop(out));
  EXPECT_EQ(std::string(out.bytes, 13), std::string(in.bytes, 13));
}

}  // namespace
}  // namespace usard
