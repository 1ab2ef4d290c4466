// Timestamps that cannot order or pair scans, as public logs have them: all
// 0, one value printed with too few digits, a 32-bit microsecond counter
// that wraps. Each is detected and named, and poses are then paired by
// index (or the pairing is refused with the reason).

#include <gtest/gtest.h>

#include <vector>

#include "usard/core/slam/timestamps.hpp"

namespace usard::slam {
namespace {

std::vector<double> steady(std::size_t n, double start = 100.0, double step = 0.1) {
  std::vector<double> t;
  for (std::size_t i = 0; i < n; ++i) t.push_back(start + step * static_cast<double>(i));
  return t;
}

TEST(Timestamps, StrictlyIncreasingTimesAreUsable) {
  const TimestampReport r = checkTimestamps(steady(50));
  EXPECT_TRUE(r.usable());
  EXPECT_EQ(r.describe(), "strictly increasing");
}

TEST(Timestamps, AllZeroIsNamed) {
  const TimestampReport r = checkTimestamps(std::vector<double>(1200, 0.0));
  EXPECT_FALSE(r.usable());
  EXPECT_EQ(r.repeated, 1199U);
  EXPECT_EQ(r.describe(), "all 1200 times are equal");
}

TEST(Timestamps, OneValuePrintedWithSixDigitsIsNamed) {
  // 1.07e9 s printed as "1.07352e+09": every scan of a 20-minute log reads
  // the same, or steps by 10^4 s now and then.
  std::vector<double> t(500, 1.07352e9);
  std::fill(t.begin() + 300, t.end(), 1.07353e9);
  const TimestampReport r = checkTimestamps(t);
  EXPECT_FALSE(r.usable());
  EXPECT_EQ(r.repeated, 498U);
  EXPECT_EQ(r.decreasing, 0U);
  EXPECT_EQ(r.describe(), "498 repeated of 500");
}

TEST(Timestamps, AWrappingMicrosecondCounterIsNamedAsAWrap) {
  // 0.1 s a scan from 4290 s: the counter of microseconds passes 2^32.
  std::vector<double> t;
  for (int i = 0; i < 100; ++i) t.push_back(std::fmod(4290.0 + 0.1 * i, 4294.967296));
  const TimestampReport r = checkTimestamps(t);
  EXPECT_FALSE(r.usable());
  EXPECT_EQ(r.decreasing, 1U);
  EXPECT_EQ(r.wraps, 1U);
  EXPECT_NE(r.describe().find("wrap of a 32-bit counter"), std::string::npos) << r.describe();
  // Going back by a second is not a wrap.
  std::vector<double> back = steady(10);
  back[5] -= 1.0;
  EXPECT_EQ(checkTimestamps(back).wraps, 0U);
  EXPECT_EQ(checkTimestamps(back).decreasing, 1U);
}

TEST(PosePairing, ByTimeWhenUsableByIndexWhenNotAndRefusedWhenNeitherWorks) {
  // Usable times: by time, the reference twice as dense.
  const auto est = steady(20, 100.0, 0.2);
  const auto ref = steady(40, 100.0, 0.1);
  const PosePairing by_time = pairPoses(est, ref, 0.005);
  ASSERT_TRUE(by_time.error.empty()) << by_time.error;
  EXPECT_FALSE(by_time.by_index);
  ASSERT_EQ(by_time.pairs.size(), 20U);
  EXPECT_EQ(by_time.pairs[3], (std::pair<std::size_t, std::size_t>{3, 6}));
  // All-zero times on both sides, one pose per scan each: by index, said.
  const std::vector<double> zeros(30, 0.0);
  const PosePairing by_index = pairPoses(zeros, zeros, 0.005);
  ASSERT_TRUE(by_index.error.empty()) << by_index.error;
  EXPECT_TRUE(by_index.by_index);
  EXPECT_EQ(by_index.pairs.size(), 30U);
  EXPECT_EQ(by_index.pairs[17], (std::pair<std::size_t, std::size_t>{17, 17}));
  EXPECT_NE(by_index.note.find("paired by index"), std::string::npos) << by_index.note;
  EXPECT_NE(by_index.note.find("all 30 times are equal"), std::string::npos) << by_index.note;
  // Broken times and different lengths: refused with the reason.
  const PosePairing refused = pairPoses(zeros, ref, 0.005);
  EXPECT_TRUE(refused.pairs.empty());
  EXPECT_NE(refused.error.find("different numbers of poses"), std::string::npos) << refused.error;
}

}  // namespace
}  // namespace usard::slam
