#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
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

  /// Writes the outputs now; returns the files written.
  Expected<std::vector<std::string>> saveOutputs();

  nlohmann::json statusJson() const;
  nlohmann::json poseJson() const;
  nlohmann::json detectionJson() const;
  nlohmann::json victimsJson() const;
  nlohmann::json hazmatsJson() const;
  /// One line for systemd's STATUS=.
  std::string statusLine() const;
  /// Samples the process CPU time; call about once a second.
  void sampleCpuLoad();

  const std::string& socketPath() const noexcept;
  const std::string& outputDirectory() const noexcept;

 private:
  struct Parts;
  explicit Daemon(std::unique_ptr<Parts> parts);
  std::string handle(const struct StatusRequest& request);

  std::unique_ptr<Parts> parts_;
  std::atomic<bool> shutdown_requested_{false};
};

/// Where outputs go: the configured directory, else $STATE_DIRECTORY, else
/// /var/lib/usard.
std::string resolveOutputDirectory(const DaemonConfig& config);
/// Where the status socket goes: the configured path, else
/// $RUNTIME_DIRECTORY/usard.sock, else <outputs>/usard.sock.
std::string resolveSocketPath(const DaemonConfig& config, const std::string& output_directory);

}  // namespace usard::daemon
