#include "usard/core/device_clock.hpp"
#include "usard/testing/files.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace usard {
namespace {

const std::string kTimestampLogs = usard::testing::sourcePath("../shared/data/hokuyo-timestamps/").string();

constexpr std::int64_t kMs = 1'000'000;

TEST(CounterUnwrapper, CountsWrapsOfA24BitCounterAndKeepsSmallBackwardSteps) {
  CounterUnwrapper unwrap(24);
  const std::uint64_t top = (std::uint64_t{1} << 24) - 1;
  EXPECT_EQ(unwrap.unwrap(top - 30), static_cast<std::int64_t>(top - 30));
  EXPECT_EQ(unwrap.unwrap(top), static_cast<std::int64_t>(top));
  EXPECT_EQ(unwrap.unwrap(4), static_cast<std::int64_t>(top + 5));
  EXPECT_EQ(unwrap.wraps(), 1U);
  // A step back across the wrap is a step back, not a lost period.
  EXPECT_EQ(unwrap.unwrap(top - 1), static_cast<std::int64_t>(top - 1));
  EXPECT_EQ(unwrap.unwrap(30), static_cast<std::int64_t>(top + 31));
  EXPECT_EQ(unwrap.wraps(), 2U);
  // Bits above the counter's width are ignored.
  EXPECT_EQ(unwrap.unwrap((std::uint64_t{7} << 24) | 40), static_cast<std::int64_t>(top + 41));
  unwrap.reset();
  EXPECT_EQ(unwrap.unwrap(100), 100);
}

TEST(CounterUnwrapper, FollowsAThirtyTwoBitCounterForHours) {
  CounterUnwrapper unwrap(32);
  std::int64_t expected = 4'294'000'000;
  std::uint64_t raw = static_cast<std::uint64_t>(expected);
  EXPECT_EQ(unwrap.unwrap(raw), expected);
  for (int i = 0; i < 100'000; ++i) {
    raw = (raw + 40'000) & 0xFFFF'FFFFU;
    expected += 40'000;
    ASSERT_EQ(unwrap.unwrap(raw), expected);
  }
  EXPECT_GT(unwrap.wraps(), 0U);
}

struct SyntheticLink {
  double drift_ppm;
  std::int64_t min_delay_ns;
  double mean_extra_delay_ms;
  std::int64_t tick_ns;
};

// A device sampling every 25 ms on a crystal off by drift_ppm, stamping with
// a counter of tick_ns, seen through a link with exponential extra delay.
struct SyntheticSample {
  std::int64_t device_ns;
  std::int64_t true_host_ns;
  std::int64_t arrival_ns;
};

std::vector<SyntheticSample> synthesize(const SyntheticLink& link, int count, std::uint32_t seed,
                                        std::int64_t device_start_ns) {
  std::mt19937 rng(seed);
  std::exponential_distribution<double> extra(1.0 / link.mean_extra_delay_ms);
  std::vector<SyntheticSample> out;
  const std::int64_t host_start = 5'000 * kMs;
  for (int i = 0; i < count; ++i) {
    const std::int64_t true_host = host_start + static_cast<std::int64_t>(i) * 25 * kMs;
    const double device_exact = static_cast<double>(device_start_ns) +
                                static_cast<double>(true_host - host_start) * (1 + link.drift_ppm * 1e-6);
    const auto device =
        static_cast<std::int64_t>(std::floor(device_exact / static_cast<double>(link.tick_ns))) * link.tick_ns;
    const auto arrival = true_host + link.min_delay_ns + static_cast<std::int64_t>(extra(rng) * 1e6);
    out.push_back({device, true_host, arrival});
  }
  return out;
}

TEST(DeviceClockMapper, RecoversDriftAndOffsetThroughAJitteryLinkAcrossTheWrap) {
  const SyntheticLink link{50.0, 2 * kMs, 3.0, kMs};
  // Start 5 s before the 24-bit millisecond counter wraps.
  const std::int64_t wrap_ms = std::int64_t{1} << 24;
  const auto samples = synthesize(link, 4800, 7, (wrap_ms - 5000) * kMs);

  CounterUnwrapper unwrap(24);
  DeviceClockOptions options;
  options.device_resolution = std::chrono::milliseconds(1);
  DeviceClockMapper mapper(options);
  std::vector<double> errors_ms;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto raw_ms = static_cast<std::uint64_t>(samples[i].device_ns / kMs);
    const std::int64_t device_ns = unwrap.unwrap(raw_ms) * kMs;
    ASSERT_EQ(mapper.add(device_ns, timeFromNanos(samples[i].arrival_ns)), DeviceClockMapper::Update::kAccepted);
    if (i < 400) continue;  // 10 s to settle
    const auto mapped = mapper.toHost(device_ns);
    ASSERT_TRUE(mapped.has_value());
    errors_ms.push_back(static_cast<double>(toNanos(*mapped) - samples[i].true_host_ns - link.min_delay_ns) / 1e6);
  }
  EXPECT_EQ(unwrap.wraps(), 1U);
  EXPECT_TRUE(mapper.driftEstimated());
  EXPECT_NEAR(mapper.driftPpm(), -50.0, 4.0);  // host runs slow against the device: negative slope of h - d
  std::sort(errors_ms.begin(), errors_ms.end(), [](double a, double b) { return std::abs(a) < std::abs(b); });
  const double p99 = std::abs(errors_ms[errors_ms.size() * 99 / 100]);
  EXPECT_LT(p99, 0.7) << "the 1 ms tick alone allows 0.5 ms";
  EXPECT_GT(mapper.meanExcessDelayS(), 0.002);  // the link's jitter shows
}

TEST(DeviceClockMapper, RestartsWhenTheDeviceCounterIsReset) {
  DeviceClockMapper mapper;
  for (int i = 0; i < 200; ++i) mapper.add(1'000'000 * kMs + i * 25 * kMs, timeFromNanos(i * 25 * kMs + 3 * kMs));
  EXPECT_EQ(mapper.windowSize(), 200U);
  // RS resets the sensor clock to about 0.
  EXPECT_EQ(mapper.add(7 * kMs, timeFromNanos(200 * 25 * kMs + 3 * kMs)), DeviceClockMapper::Update::kJumped);
  EXPECT_EQ(mapper.jumps(), 1U);
  EXPECT_EQ(mapper.windowSize(), 1U);
  EXPECT_EQ(toNanos(*mapper.toHost(7 * kMs)), 200 * 25 * kMs + 3 * kMs);
  // A counter that leaps forward is a jump too.
  EXPECT_EQ(mapper.add(900'000 * kMs, timeFromNanos(201 * 25 * kMs + 3 * kMs)), DeviceClockMapper::Update::kJumped);
  // A small step back is only out of order.
  EXPECT_EQ(mapper.add(899'990 * kMs, timeFromNanos(202 * 25 * kMs)), DeviceClockMapper::Update::kOutOfOrder);
  EXPECT_EQ(mapper.outOfOrder(), 1U);
}

TEST(DeviceClockMapper, KeepsTheFastestOfRepeatedStampsAndForgetsOldPairs) {
  DeviceClockOptions options;
  options.window = std::chrono::seconds(1);
  options.capacity = 16;
  DeviceClockMapper mapper(options);
  mapper.add(0, timeFromNanos(10 * kMs));
  mapper.add(0, timeFromNanos(4 * kMs));  // the same stamp, seen sooner
  EXPECT_EQ(mapper.windowSize(), 1U);
  EXPECT_EQ(toNanos(*mapper.toHost(0)), 4 * kMs);
  for (int i = 1; i <= 100; ++i) mapper.add(i * 100 * kMs, timeFromNanos(i * 100 * kMs + 6 * kMs));
  EXPECT_LE(mapper.windowSize(), 11U);
  EXPECT_EQ(mapper.offsetNs(), 6 * kMs);  // the early pair has aged out
  EXPECT_FALSE(DeviceClockMapper().toHost(0).has_value());
}

// ---- The real logs (seqsense/urg_stamped test data) ------------------------

struct Row {
  std::vector<double> values;
};

std::vector<Row> readColumns(const std::string& path) {
  std::ifstream in(path);
  std::vector<Row> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    Row row;
    double v = 0;
    while (fields >> v) row.values.push_back(v);
    if (!row.values.empty()) rows.push_back(row);
  }
  return rows;
}

// Seconds since the epoch as read from the logs carry about 0.2 µs of
// resolution in a double: plenty for millisecond stamps.
TimePoint hostTime(double epoch_s, double base_s) {
  return timeFromNanos(std::llround((epoch_s - base_s) * 1e9));
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

// scan7.dat: host arrival, urg_stamped's estimate, device stamp [ms] of a
// UST-type sensor at 40 Hz; scan7_gt.dat: device stamp, the true scan time,
// the true send time.
TEST(DeviceClockMapperOnRealLogs, Scan7DriftAndStampJitterAgainstTheTruth) {
  const auto scans = readColumns(kTimestampLogs + "scan7.dat");
  const auto truth = readColumns(kTimestampLogs + "scan7_gt.dat");
  ASSERT_EQ(scans.size(), 7632U);
  ASSERT_EQ(truth.size(), scans.size());
  const double base = scans.front().values[0];

  CounterUnwrapper unwrap(24);
  DeviceClockOptions options;
  options.device_resolution = std::chrono::milliseconds(1);
  DeviceClockMapper mapper(options);
  std::vector<double> ours_ms;
  std::vector<double> theirs_ms;
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const auto& s = scans[i].values;
    ASSERT_EQ(static_cast<std::int64_t>(truth[i].values[0]), static_cast<std::int64_t>(s[2]));
    const std::int64_t device_ns = unwrap.unwrap(static_cast<std::uint64_t>(s[2])) * kMs;
    mapper.add(device_ns, hostTime(s[0], base));
    if (i < 400) continue;  // 10 s to settle, as urg_stamped's own estimate
    const double true_scan_ms = (truth[i].values[1] - base) * 1e3;
    ours_ms.push_back(static_cast<double>(toNanos(*mapper.toHost(device_ns))) / 1e6 - true_scan_ms);
    theirs_ms.push_back((s[1] - base) * 1e3 - true_scan_ms);
  }
  // The true drift: the true scan times against the device's stamps.
  const double span_true = truth.back().values[1] - truth.front().values[1];
  const double span_device = (truth.back().values[0] - truth.front().values[0]) * 1e-3;
  const double true_drift_ppm = (span_true / span_device - 1) * 1e6;
  // The mapping contains the link's constant latency (scan to arrival, about
  // 20 ms), which no one-way pair can see; what it must get right is
  // everything else.
  const double latency = quantile(ours_ms, 0.5);
  std::vector<double> residual;
  for (double e : ours_ms) residual.push_back(std::abs(e - latency));
  const double their_latency = quantile(theirs_ms, 0.5);
  std::vector<double> their_residual;
  for (double e : theirs_ms) their_residual.push_back(std::abs(e - their_latency));
  std::printf(
      "scan7: drift %.2f ppm (true %.2f); latency %.3f ms; |stamp error| p50 %.3f p95 %.3f max %.3f ms "
      "(urg_stamped: p50 %.3f p95 %.3f max %.3f)\n",
      mapper.driftPpm(), true_drift_ppm, latency, quantile(residual, 0.5), quantile(residual, 0.95),
      quantile(residual, 1.0), quantile(their_residual, 0.5), quantile(their_residual, 0.95),
      quantile(their_residual, 1.0));
  EXPECT_NEAR(mapper.driftPpm(), true_drift_ppm, 5.0);
  EXPECT_NEAR(latency, 20.0, 1.0);
  EXPECT_LT(quantile(residual, 0.95), 0.6);
  EXPECT_LT(quantile(residual, 1.0), 1.0);
}

// dev_test*.dat: TM1 round trips to a UST and a UTM: request sent, reply
// received, device time [ms].
TEST(DeviceClockMapperOnRealLogs, TmRoundTripsGiveAnOffsetEverySampleAgreesWith) {
  for (const char* file : {"dev_test.dat", "dev_test-utm.dat"}) {
    const auto rows = readColumns(kTimestampLogs + file);
    ASSERT_GT(rows.size(), 40U) << file;
    const double base = rows.front().values[0];
    std::vector<ClockRoundTrip> trips;
    for (const auto& r : rows)
      trips.push_back(
          {hostTime(r.values[0], base), hostTime(r.values[1], base), static_cast<std::int64_t>(r.values[2]) * kMs});
    const auto offset = estimateOffset(trips.data(), trips.size(), std::chrono::milliseconds(1));
    ASSERT_TRUE(offset.has_value());
    EXPECT_TRUE(offset->consistent) << file;
    EXPECT_LT(offset->half_width_ns, 700'000) << file;
    std::printf("%s: %zu round trips, offset known to +-%.3f ms\n", file, trips.size(),
                static_cast<double>(offset->half_width_ns) / 1e6);
    for (const auto& t : trips) {
      // The device read its clock between the request and the reply.
      const std::int64_t mapped = t.device_ns + offset->offset_ns;
      EXPECT_GE(mapped + kMs, toNanos(t.sent)) << file;
      EXPECT_LE(mapped, toNanos(t.received)) << file;
    }
  }
  // A clock that jumps between round trips leaves no common interval.
  const std::vector<ClockRoundTrip> jumped{{timeFromNanos(0), timeFromNanos(kMs), 0},
                                           {timeFromNanos(10 * kMs), timeFromNanos(11 * kMs), 500 * kMs}};
  const auto fallback = estimateOffset(jumped.data(), jumped.size(), std::chrono::milliseconds(1));
  ASSERT_TRUE(fallback.has_value());
  EXPECT_FALSE(fallback->consistent);
  EXPECT_FALSE(estimateOffset(nullptr, 0, std::chrono::milliseconds(1)).has_value());
}

}  // namespace
}  // namespace usard
