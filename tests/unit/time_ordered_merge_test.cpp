#include <gtest/gtest.h>

#include <vector>

#include "usard/core/time_ordered_merge.hpp"

namespace usard {
namespace {

TimePoint ms(int v) {
  return timeFromNanos(static_cast<std::int64_t>(v) * 1'000'000);
}

MergeSource head(int t, int watermark = 0) {
  return {ms(t), ms(watermark), false};
}
MergeSource empty(int watermark) {
  return {std::nullopt, ms(watermark), false};
}
MergeSource done() {
  return {std::nullopt, ms(0), true};
}

TEST(TimeOrderedMerge, PicksTheOldestHead) {
  std::vector<MergeSource> s{head(30), head(10), head(20)};
  EXPECT_EQ(selectNextSource(s), 1U);
}

TEST(TimeOrderedMerge, WaitsForAStreamThatMightStillSendOlderData) {
  std::vector<MergeSource> s{head(30), empty(20)};
  std::size_t blocker = 99;
  EXPECT_FALSE(selectNextSource(s, &blocker).has_value());
  EXPECT_EQ(blocker, 1U);
}

TEST(TimeOrderedMerge, GoesOnceTheWatermarkPassesTheHead) {
  std::vector<MergeSource> s{head(30), empty(31)};
  EXPECT_EQ(selectNextSource(s), 0U);
}

TEST(TimeOrderedMerge, IgnoresFinishedStreams) {
  std::vector<MergeSource> s{done(), head(5), done()};
  EXPECT_EQ(selectNextSource(s), 1U);
}

TEST(TimeOrderedMerge, NothingQueuedMeansNothingToDispatch) {
  std::vector<MergeSource> s{empty(100), done()};
  EXPECT_FALSE(selectNextSource(s).has_value());
}

TEST(TimeOrderedMerge, TiesGoToTheLowerIndex) {
  std::vector<MergeSource> s{head(10), head(10)};
  EXPECT_EQ(selectNextSource(s), 0U);
  // A lower-index stream that may still send t=10 must be waited for...
  std::vector<MergeSource> lower_pending{empty(10), head(10)};
  EXPECT_FALSE(selectNextSource(lower_pending).has_value());
  // ...a higher-index one need not be.
  std::vector<MergeSource> higher_pending{head(10), empty(10)};
  EXPECT_EQ(selectNextSource(higher_pending), 0U);
}

TEST(TimeOrderedMerge, ProducesAGlobalTimeOrderFromInterleavedStreams) {
  std::vector<std::vector<int>> streams{{0, 10, 20, 30}, {5, 6, 25}, {1, 29}};
  std::vector<std::size_t> next(streams.size(), 0);
  std::vector<int> order;
  while (true) {
    std::vector<MergeSource> s;
    for (std::size_t i = 0; i < streams.size(); ++i) {
      if (next[i] < streams[i].size())
        s.push_back(head(streams[i][next[i]]));
      else
        s.push_back(done());
    }
    const auto pick = selectNextSource(s);
    if (!pick) break;
    order.push_back(streams[*pick][next[*pick]++]);
  }
  EXPECT_EQ(order, (std::vector<int>{0, 1, 5, 6, 10, 20, 25, 29, 30}));
}

}  // namespace
}  // namespace usard
