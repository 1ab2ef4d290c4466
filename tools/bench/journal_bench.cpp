// Crash-safety costs. What the fusion thread pays per change to an object
// (handing it to the journal thread's queue) against what it would pay
// writing the record itself (encode and write(2) into the page cache, the
// reference, measured in the same run), and what an fsync per record would
// cost instead of one per journal_fsync_period_s. Then the map
// state of a 20 m x 20 m mapped area (encoding, and writing it atomically).
//   build/release/tools/bench/journal_bench [--benchmark_filter=...]
// The journal and map state go to $TMPDIR (the state folder's disk is the
// robot's: measure there with TMPDIR=<outputs>/state).

#include <benchmark/benchmark.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/daemon/map_state.hpp"
#include "usard/daemon/persistence.hpp"
#include "usard/daemon/world_model_journal.hpp"

namespace usard::daemon {
namespace {

std::filesystem::path scratch(const char* name) {
  const char* tmp = std::getenv("TMPDIR");
  const auto dir = std::filesystem::path(tmp != nullptr ? tmp : "/tmp") /
                   ("usard-journal-bench-" + std::to_string(::getpid()) + "-" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

JournalRecord sampleRecord(std::uint64_t version) {
  JournalRecord r;
  r.type = JournalRecordType::kObject;
  r.model_version = version;
  r.object.id = static_cast<std::uint32_t>(version % 50 + 1);
  r.object.position = {3.0, -1.5, 0.4};
  r.object.covariance = Eigen::Matrix3d::Identity() * 0.04;
  r.object.confidence = 0.7;
  return r;
}

// The fusion thread's cost per change: a push into the journal thread's
// queue, against encoding the record and appending it with write(2) on the
// fusion thread itself (the reference), alternating in bursts of 64 (a
// busy frame's changes), each timed on its own. The writer drains between
// bursts (untimed), so that every push finds room. The reported time is a
// burst's hand-off; per record and the ratio are in the counters.
void BM_JournalHandOffAgainstWritingInline(benchmark::State& state) {
  using Clock = std::chrono::steady_clock;
  constexpr int kBurst = 64;
  const auto dir = scratch("handoff");
  JournalOptions o;
  o.directory = dir.string();
  auto journal = WorldModelJournal::create(o, RestoredState{});
  if (!journal) {
    state.SkipWithError(journal.error().message.c_str());
    return;
  }
  const std::size_t capacity = (*journal)->room();
  std::jthread writer([&j = **journal](const std::stop_token& st) { j.run(st); });
  const int fd = ::open((dir / "inline").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  std::string buffer;
  std::uint64_t version = 0, full = 0;
  double handoff_s = 0.0, inline_s = 0.0;
  std::vector<JournalRecord> records;
  for (int i = 0; i < kBurst; ++i) records.push_back(sampleRecord(static_cast<std::uint64_t>(i)));
  for (auto _ : state) {
    while ((*journal)->room() < capacity) std::this_thread::yield();
    auto t0 = Clock::now();
    for (JournalRecord& r : records) {
      r.model_version = ++version;
      if (!(*journal)->push(r)) ++full;
    }
    const double handoff = std::chrono::duration<double>(Clock::now() - t0).count();
    t0 = Clock::now();
    for (const JournalRecord& r : records) {
      buffer.clear();
      appendJournalRecord(r, buffer);
      if (writeAll(fd, buffer).error != 0) state.SkipWithError("write failed");
    }
    inline_s += std::chrono::duration<double>(Clock::now() - t0).count();
    handoff_s += handoff;
    state.SetIterationTime(handoff);
  }
  state.counters["inline_over_handoff"] = inline_s / std::max(handoff_s, 1e-12);
  const double pushed = static_cast<double>(state.iterations()) * kBurst;
  state.counters["handoff_ns_per_record"] = 1e9 * handoff_s / pushed;
  state.counters["inline_ns_per_record"] = 1e9 * inline_s / pushed;
  state.counters["queue_full"] = static_cast<double>(full);
  ::close(fd);
  writer.request_stop();
  writer.join();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_JournalHandOffAgainstWritingInline)->UseManualTime()->Iterations(4000)->Unit(benchmark::kMicrosecond);

// What journal_fsync_period_s saves: an fsync after every record.
void BM_JournalWriteAndFsyncEachRecord(benchmark::State& state) {
  const auto dir = scratch("fsync");
  const int fd = ::open((dir / "journal").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  std::string buffer;
  std::uint64_t version = 0;
  for (auto _ : state) {
    buffer.clear();
    appendJournalRecord(sampleRecord(++version), buffer);
    if (writeAll(fd, buffer).error != 0 || ::fsync(fd) != 0) state.SkipWithError("write failed");
  }
  ::close(fd);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_JournalWriteAndFsyncEachRecord)->Unit(benchmark::kMicrosecond)->Iterations(200);

/// A 20 m x 20 m room at 5 cm, its walls and free space scanned from inside.
slam::LogOddsGrid mappedRoom() {
  slam::LogOddsGrid g{slam::LogOddsGridOptions{}};
  std::vector<Eigen::Vector2d> ends;
  for (const double cx : {-5.0, 0.0, 5.0}) {
    for (const double cy : {-5.0, 0.0, 5.0}) {
      ends.clear();
      for (int i = 0; i < 1440; ++i) {
        const double a = 2.0 * std::numbers::pi * i / 1440.0;
        const double c = std::cos(a), s = std::sin(a);
        const double tx = c > 0 ? (10.0 - cx) / c : (c < 0 ? (-10.0 - cx) / c : 1e9);
        const double ty = s > 0 ? (10.0 - cy) / s : (s < 0 ? (-10.0 - cy) / s : 1e9);
        const double t = std::min(tx, ty);
        ends.emplace_back(cx + t * c, cy + t * s);
      }
      g.applyScan({cx, cy}, ends);
    }
  }
  return g;
}

void BM_MapStateEncode20x20m(benchmark::State& state) {
  const slam::LogOddsGrid map = mappedRoom();
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::string encoded = encodeMapState(map, {1, 2, 0.5}, 10.0);
    bytes = encoded.size();
    benchmark::DoNotOptimize(encoded.data());
  }
  state.counters["file_bytes"] = static_cast<double>(bytes);
  state.counters["known_cells"] = static_cast<double>(map.knownCells());
}
BENCHMARK(BM_MapStateEncode20x20m)->Unit(benchmark::kMillisecond);

void BM_MapStateWriteAtomically20x20m(benchmark::State& state) {
  const slam::LogOddsGrid map = mappedRoom();
  const auto dir = scratch("map");
  for (auto _ : state) {
    if (!writeMapState(dir.string(), map, {1, 2, 0.5}, 10.0)) state.SkipWithError("write failed");
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_MapStateWriteAtomically20x20m)->Unit(benchmark::kMillisecond)->Iterations(20);

}  // namespace
}  // namespace usard::daemon

BENCHMARK_MAIN();
