// The daemon in-process, for what ThreadSanitizer must see: readers that
// park the fusion and loop-closure threads to copy their map, and saves that
// arrive while the daemon shuts down.

#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <thread>
#include <vector>

#include "usard/daemon/config.hpp"
#include "usard/daemon/daemon.hpp"
#include "usard/daemon/owner_pause.hpp"

namespace usard::daemon {
namespace {

using namespace std::chrono_literals;

TEST(OwnerPause, TheReaderReadsOnlyWhileTheOwnerIsParked) {
  OwnerPause pause;
  hal::Doorbell bell;
  std::atomic<bool> stop{false};
  std::atomic<bool> owner_inside{false};
  std::vector<int> state;  // owned by the owner thread, copied by readers
  pause.setRunning(true);
  std::thread owner([&] {
    while (!stop.load()) {
      pause.safePoint();
      owner_inside.store(true);
      state.push_back(static_cast<int>(state.size()));  // the owner's work
      owner_inside.store(false);
      const std::uint32_t ticket = bell.ticket();
      bell.waitFor(ticket, 1ms);
    }
    pause.setRunning(false);
  });
  std::size_t last = 0;
  for (int i = 0; i < 200; ++i) {
    std::vector<int> copy;
    ASSERT_TRUE(pause.whilePaused(
        [&] {
          EXPECT_FALSE(owner_inside.load()) << "the owner ran while the reader read";
          copy = state;
        },
        2s, &bell));
    EXPECT_GE(copy.size(), last);
    for (std::size_t k = 0; k < copy.size(); ++k) ASSERT_EQ(copy[k], static_cast<int>(k));
    last = copy.size();
  }
  stop.store(true);
  owner.join();
  // Once the owner is gone, a reader reads at once.
  bool read = false;
  EXPECT_TRUE(pause.whilePaused([&] { read = true; }, 1ms, nullptr));
  EXPECT_TRUE(read);
}

TEST(OwnerPause, AnOwnerThatNeverComesRoundTimesOut) {
  OwnerPause pause;
  pause.setRunning(true);  // running, but never at a safe point
  bool read = false;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(pause.whilePaused([&] { read = true; }, 50ms, nullptr));
  EXPECT_FALSE(read);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 50ms);
}

/// The room scenario, all simulated, as fast as possible, outputs in a
/// scratch folder.
DaemonConfig roomConfig(const std::string& outputs, double duration_s) {
  auto loaded = loadConfigFile(USARD_SOURCE_DIR "/config/sim-room.yaml");
  EXPECT_TRUE(loaded.has_value());
  DaemonConfig c = *loaded;
  c.outputs.directory = outputs;
  c.simulation.speed = 0.0;
  c.simulation.duration_s = duration_s;
  return c;
}

TEST(DaemonLifecycle, SavesWhileTheMissionRunsAndWhileItShutsDownWithoutARace) {
  const std::string root =
      (std::filesystem::temp_directory_path() / ("usard-lifecycle-" + std::to_string(::getpid()))).string();
  std::filesystem::remove_all(root);
  auto created = Daemon::create(roomConfig(root, 0.0));
  ASSERT_TRUE(created.has_value()) << created.error().message;
  Daemon& daemon = **created;
  ASSERT_TRUE(daemon.start().has_value());
  // A save thread (as the status thread answers `save`) runs through the
  // mission and on into the shutdown below.
  std::atomic<bool> stop_saving{false};
  std::atomic<int> saves_with_map{0};
  std::thread saver([&] {
    while (!stop_saving.load()) {
      const Daemon::SaveReport r = daemon.saveOutputs("test");
      EXPECT_TRUE(r.ok()) << (r.failed.empty() ? "" : r.failed.front());
      for (const auto& f : r.written) {
        if (f.ends_with("map.pgm")) ++saves_with_map;
      }
      std::this_thread::sleep_for(20ms);
    }
  });
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (saves_with_map.load() < 3 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(10ms);
  EXPECT_GE(saves_with_map.load(), 3) << "saves while running write the map";
  daemon.stop();  // the saver keeps saving while the threads are joined
  std::this_thread::sleep_for(50ms);
  stop_saving.store(true);
  saver.join();
  const Daemon::SaveReport last = daemon.saveOutputs("shutdown");
  EXPECT_TRUE(last.ok());
  EXPECT_TRUE(std::filesystem::exists(daemon.outputDirectory() + "/map.pgm"));
  created->reset();
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace usard::daemon
