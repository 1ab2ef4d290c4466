// The fusion thread's latency histogram: its quantiles are the exact
// sample quantiles to within one 0.25 ms bin, and samples past its range
// are kept and counted, not lost.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "usard/daemon/latency_histogram.hpp"

namespace usard::daemon {
namespace {

TEST(LatencyHistogram, QuantilesAreTheSampleQuantilesWithinOneBin) {
  LatencyHistogram h;
  EXPECT_TRUE(std::isnan(h.quantileMs(0.5)));
  std::mt19937 rng(5);
  std::lognormal_distribution<double> latency(1.5, 0.8);  // a long tail, mostly a few ms
  std::vector<double> samples;
  for (int i = 0; i < 20000; ++i) {
    samples.push_back(latency(rng));
    h.add(samples.back());
  }
  std::sort(samples.begin(), samples.end());
  for (const double q : {0.5, 0.9, 0.99, 0.999}) {
    const double exact = samples[static_cast<std::size_t>(std::ceil(q * static_cast<double>(samples.size()))) - 1];
    EXPECT_GE(h.quantileMs(q), exact - 1e-9) << q;
    EXPECT_LE(h.quantileMs(q), exact + LatencyHistogram::kBinMs) << q;
  }
  EXPECT_EQ(h.count(), samples.size());
  EXPECT_DOUBLE_EQ(h.maxMs(), samples.back());
  EXPECT_EQ(h.overflows(), 0U);
}

TEST(LatencyHistogram, SamplesPastTheRangeAreCountedAndNegativeOrNanOnesHandled) {
  LatencyHistogram h;
  h.add(-3.0);  // a clock step: counted as 0
  h.add(NAN);   // not a sample
  h.add(2500.0);
  EXPECT_EQ(h.count(), 2U);
  EXPECT_EQ(h.overflows(), 1U);
  EXPECT_DOUBLE_EQ(h.maxMs(), 2500.0);
  EXPECT_LE(h.quantileMs(0.5), LatencyHistogram::kBinMs);
  EXPECT_GE(h.quantileMs(1.0), 1000.0) << "the tail reads at least the range";
}

}  // namespace
}  // namespace usard::daemon
