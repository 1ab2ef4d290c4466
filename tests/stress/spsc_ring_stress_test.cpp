// Multi-million-item producer/consumer runs of both rings on two threads.
// They check ordering and the absence of torn or invented items; under the
// tsan preset ThreadSanitizer checks the memory orders.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

#include "usard/core/sanitizers.hpp"
#include "usard/core/spsc_ring.hpp"

namespace usard {
namespace {

#if defined(USARD_TSAN)
constexpr std::uint64_t kItems = 2'000'000;  // TSAN runs ~10x slower
#else
constexpr std::uint64_t kItems = 20'000'000;
#endif

TEST(SpscFifoStress, EveryItemArrivesOnceInOrder) {
  SpscFifo<std::uint64_t> ring(1024);
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems;) {
      if (ring.tryPush(i)) ++i;
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t value = 0;
  while (expected < kItems) {
    if (ring.tryPop(value)) {
      ASSERT_EQ(value, expected);
      ++expected;
    }
  }
  producer.join();
  EXPECT_EQ(ring.stats().pushed, kItems);
}

/// A payload whose fields must agree: a torn copy would not.
struct Checked {
  std::uint64_t sequence;
  std::uint64_t complement;
  std::uint64_t square;
  std::uint64_t padding[5];
};

Checked makeChecked(std::uint64_t s) {
  Checked c{};
  c.sequence = s;
  c.complement = ~s;
  c.square = s * s;
  for (auto& p : c.padding) p = s ^ 0x5a5a5a5a5a5a5a5aULL;
  return c;
}

TEST(SpscLatestRingStress, NoTornReadsAndStrictlyIncreasing) {
  SpscLatestRing<Checked> ring(4);  // tiny: the producer overwrites constantly
  std::atomic<bool> done{false};
  std::uint64_t producer_drops = 0;
  std::thread producer([&] {
    Checked dropped{};
    for (std::uint64_t i = 1; i <= kItems; ++i) {
      if (ring.push(makeChecked(i), &dropped)) {
        ++producer_drops;
        EXPECT_EQ(dropped.complement, ~dropped.sequence);  // what came back is a whole item
      }
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t received = 0;
  Checked c{};
  while (true) {
    const bool finished = done.load(std::memory_order_acquire);
    while (ring.tryPop(c)) {
      ASSERT_EQ(c.complement, ~c.sequence) << "torn item";
      ASSERT_EQ(c.square, c.sequence * c.sequence) << "torn item";
      ASSERT_EQ(c.padding[4], c.sequence ^ 0x5a5a5a5a5a5a5a5aULL) << "torn item";
      ASSERT_GT(c.sequence, last) << "items must come out in order, each at most once";
      last = c.sequence;
      ++received;
    }
    if (finished) break;
  }
  producer.join();
  EXPECT_EQ(last, kItems) << "the newest item is never lost";
  EXPECT_EQ(received + producer_drops, kItems) << "every item is either received or counted as dropped";
  EXPECT_EQ(ring.stats().overflows, producer_drops);
}

}  // namespace
}  // namespace usard
