#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "usard/daemon/shared_snapshots.hpp"

namespace usard::daemon {
namespace {

struct Versioned {
  std::uint64_t number{0};
  std::vector<std::uint64_t> items;  ///< every item equals number
};

TEST(SharedSnapshots, ALeaseKeepsItsVersionWhileNewerOnesArePublished) {
  Versioned initial;
  initial.items.reserve(16);
  SharedSnapshots<Versioned> shared(initial, 3);
  EXPECT_EQ(shared.read()->number, 0U) << "the initial value is the first version";

  Versioned* d = shared.draft();
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(shared.draft(), d) << "the same draft until it is published";
  d->number = 1;
  d->items.assign(5, 1);
  ASSERT_TRUE(shared.publish());
  EXPECT_EQ(shared.version(), 1U);

  const auto held = shared.read();
  for (std::uint64_t n = 2; n < 10; ++n) {
    Versioned* next = shared.draft();
    ASSERT_NE(next, nullptr) << n;
    EXPECT_NE(next, &*held) << "the writer never writes a leased slot";
    next->number = n;
    next->items.assign(5, n);
    ASSERT_TRUE(shared.publish());
  }
  EXPECT_EQ(held->number, 1U);
  EXPECT_EQ(held->items, std::vector<std::uint64_t>(5, 1));
  EXPECT_EQ(shared.read()->number, 9U);
  EXPECT_FALSE(shared.publish()) << "nothing drafted";
}

TEST(SharedSnapshots, WithEverySlotLeasedTheWriterSkipsAndCountsIt) {
  SharedSnapshots<Versioned> shared({}, 2);
  auto first = shared.read();  // slot 0: current and leased
  Versioned* d = shared.draft();
  ASSERT_NE(d, nullptr);
  d->number = 1;
  ASSERT_TRUE(shared.publish());  // slot 1 current
  auto second = shared.read();
  EXPECT_EQ(shared.draft(), nullptr) << "slot 0 is leased, slot 1 is the current version";
  EXPECT_EQ(shared.skipped(), 1U);
  first = {};  // the lease on slot 0 goes
  EXPECT_NE(shared.draft(), nullptr);
  EXPECT_EQ(second->number, 1U);
}

TEST(SharedSnapshots, ReadersOnOtherThreadsSeeWholeVersionsInOrder) {
  Versioned initial;
  initial.items.reserve(64);
  SharedSnapshots<Versioned> shared(initial, 4);
  std::atomic<bool> done{false};
  std::atomic<int> torn{0};
  std::atomic<int> backwards{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      std::uint64_t last = 0;
      while (!done.load(std::memory_order_acquire)) {
        const auto v = shared.read();
        for (const std::uint64_t item : v->items) {
          if (item != v->number) ++torn;
        }
        if (v->number < last) ++backwards;
        last = v->number;
      }
    });
  }
  std::uint64_t published = 0;
  for (std::uint64_t n = 1; n <= 20000; ++n) {
    Versioned* d = shared.draft();
    if (d == nullptr) continue;
    d->number = n;
    d->items.assign(1 + n % 64, n);
    if (shared.publish()) ++published;
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) t.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_EQ(backwards.load(), 0);
  EXPECT_GT(published, 1000U);
  EXPECT_EQ(shared.version(), published);
}

}  // namespace
}  // namespace usard::daemon
