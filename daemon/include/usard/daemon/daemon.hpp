#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/daemon/config.hpp"

namespace usard::daemon {

/// The whole process wired together: clock, device threads, detection stage,
/// fusion thread, status server and outputs. main() only parses arguments,
/// handles signals and talks to systemd.
class Daemon {
 public:
  /// Builds every part; opens nothing yet. Fails with a config error when a
  /// backend named in the config is not in this build.
  static Expected<std::unique_ptr<Daemon>> create(const DaemonConfig& config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Starts the status server, then every thread.
  Status start();
  /// Stops and joins all threads in dependency order, then the server.
  void stop();

  /// Every device has made its first open attempt.
  bool devicesUp() const;
  /// Devices the config marks required that could not be opened (or have
  /// not answered the first open yet), each with the reason.
  std::vector<std::string> missingRequiredDevices() const;
  bool missionComplete() const;
  std::uint64_t fusionIterations() const;
  bool shutdownRequested() const noexcept { return shutdown_requested_.load(std::memory_order_acquire); }
  void requestShutdown() noexcept { shutdown_requested_.store(true, std::memory_order_release); }

  /// What one save wrote, and each file it could not write with the reason.
  struct SaveReport {
    std::vector<std::string> written;
    std::vector<std::string> failed;  ///< "PATH: reason"
    [[nodiscard]] bool ok() const noexcept { return failed.empty(); }
  };
  /// Writes every output now, the map included, each file on its own: one
  /// that fails (a full disk) does not stop the others, and everything stays
  /// in memory for the next save. Any thread; one save at a time. `why`
  /// goes into the log ("request", "autosave", "SIGUSR1", "shutdown", ...).
  SaveReport saveOutputs(std::string_view why);
  /// Main thread, every loop: every world_model.map_state_period_s of the
  /// daemon's clock, the map a restart of this mission maps on from
  /// (state/map-state.bin). Saves write it too.
  void saveMapStateIfDue();

  /// After a failed start: removes this run's folder (it holds only
  /// run.json) and the output root if this run created them, and points
  /// <root>/latest back where it pointed before.
  void discardRun();

  nlohmann::json statusJson() const;
  nlohmann::json poseJson() const;
  nlohmann::json detectionJson() const;
  nlohmann::json victimsJson() const;
  nlohmann::json hazmatsJson() const;
  /// One line for systemd's STATUS=.
  std::string statusLine() const;
  /// Main thread, every loop (about 10 Hz): logs each operational event
  /// when it happens (a device stalling, recovering, failing, counting
  /// errors or losses; an injected fault; the filter rejecting an input;
  /// SLAM's state) and keeps the mission's record of them.
  void watchHealth();
  /// The end-of-mission line: the status line and what went wrong.
  std::string missionSummary() const;
  /// Samples the process CPU time; call about once a second.
  void sampleCpuLoad();

  const std::string& socketPath() const noexcept;
  /// This run's folder, <root>/runs/<run id> (set by start()).
  const std::string& outputDirectory() const noexcept;
  const std::string& outputRoot() const noexcept;
  const std::string& runId() const noexcept;

 private:
  struct Parts;
  explicit Daemon(std::unique_ptr<Parts> parts);
  std::string handle(const struct StatusRequest& request);
  /// confirm / discard: the operator's verdict on one object.
  std::string verdictReply(const struct StatusRequest& request);
  /// Points <root>/latest at this run's folder (start()).
  void publishRun();
  /// The whole map now (see saveOutputs); nullopt with `missing` saying why.
  std::optional<slam::LogOddsGrid> currentMap(std::string& missing);

  std::unique_ptr<Parts> parts_;
  std::atomic<bool> shutdown_requested_{false};
};

/// The output root: the configured directory, else $STATE_DIRECTORY, else
/// /var/lib/usard. Each run writes into its own folder under it.
std::string resolveOutputDirectory(const DaemonConfig& config);
/// Where the status socket goes: the configured path, else
/// $RUNTIME_DIRECTORY/usard.sock, else <outputs>/usard.sock.
std::string resolveSocketPath(const DaemonConfig& config, const std::string& output_directory);

}  // namespace usard::daemon
