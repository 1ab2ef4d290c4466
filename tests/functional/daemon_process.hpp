#pragma once

// Runs usard and usarctl as separate processes for the functional tests.

#include <sys/types.h>

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usard/testing/sanitized.hpp"

namespace usard::testing {

/// Whether this build can keep the simulator in real time. Under a
/// sanitizer the rendered cameras run several times slower than real time
/// (sim_bench: the visual camera at about 1x), so rates and queue overflows
/// at speed 1 say nothing there; the release build asserts them.
inline constexpr bool kRealTimeCapable = !kSanitizedBuild;

/// The config text with the visual and thermal cameras at `hz`, for a
/// mission that checks SLAM, the filter or the outputs but not the cameras.
/// Under ASan rendering takes most of a simulated mission (sim-room, 20 s at
/// speed 0: 51 s with the cameras at 15 and 8.7 Hz, 19 s at 1 Hz), so
/// DaemonProcess runs them at 1 Hz there unless a test asks otherwise; the
/// renderer's code is the same at any rate. Aborts if a camera or its rate
/// is missing, so that a changed config cannot make it a no-op.
std::string withCameraRate(std::string config_text, double hz);
/// The same for the visual camera alone.
std::string withVisualCameraRate(std::string config_text, double hz);

/// withCameraRate(config_text, 1) in a sanitizer build, the text unchanged
/// otherwise (the release build runs every mission at the configured rates).
std::string camerasSlowedUnderSanitizer(std::string config_text);

/// `config` as DaemonProcess runs it in this build (see
/// DaemonProcess::CameraRates): under a sanitizer a copy in `dir` with the
/// people detector off and the cameras at 1 Hz, otherwise `config` itself.
std::string configForThisBuild(const std::string& config, const std::string& dir);

struct CommandResult {
  int exit_code{-1};  ///< -1: killed by a signal or timed out
  std::string out;
  std::string err;
};

/// Runs a command to completion (killed after `timeout`).
CommandResult runCommand(const std::vector<std::string>& argv, std::chrono::milliseconds timeout,
                         const std::map<std::string, std::string>& env = {});

/// A fresh directory under /tmp, removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// A usard process with its own output directory and socket.
class DaemonProcess {
 public:
  enum class CameraRates { kOneHertzUnderSanitizer, kAsConfigured };
  struct Options {
    std::string config = USARD_SOURCE_DIR "/config/sim.yaml";  // literal concatenation (GCC 12 warns on operator+ here)
    std::vector<std::string> extra_args;
    std::map<std::string, std::string> env;
    /// Under a sanitizer the config's cameras run at 1 Hz by default
    /// (configForThisBuild in daemon_process.cpp); the release build runs
    /// every mission at the configured rates.
    CameraRates camera_rates = CameraRates::kOneHertzUnderSanitizer;
    /// The outputs root (with the state folder and the socket); empty: a
    /// temporary folder of this process's own. Several runs share one to
    /// resume a mission.
    std::string outputs_root;

    static Options withArgs(std::vector<std::string> args) {
      Options o;
      o.extra_args = std::move(args);
      return o;
    }
    static Options withEnv(std::map<std::string, std::string> environment) {
      Options o;
      o.env = std::move(environment);
      return o;
    }
  };
  explicit DaemonProcess(Options options);
  ~DaemonProcess();
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  bool waitForSocket(std::chrono::milliseconds timeout) const;
  /// The exit status, or nullopt if still running after `timeout`; -signal
  /// if killed by a signal.
  std::optional<int> waitExit(std::chrono::milliseconds timeout);
  void sendSignal(int sig) const;
  bool running();

  /// `usarctl --socket <ours> <args...>`.
  CommandResult usarctl(const std::vector<std::string>& args,
                        std::chrono::milliseconds timeout = std::chrono::seconds(10)) const;
  /// One request over the socket; the parsed reply, or nullopt.
  std::optional<nlohmann::json> request(const nlohmann::json& req) const;

  std::string stderrText() const;
  /// This run's outputs: <root>/latest, the link to runs/<run id>.
  std::string outputs() const { return root_ + "/latest"; }
  /// The output root (--outputs): runs/, latest and the socket.
  const std::string& outputsRoot() const { return root_; }
  std::string socketPath() const { return root_ + "/usard.sock"; }
  pid_t pid() const { return pid_; }

 private:
  TempDir dir_;
  std::string root_;  ///< the outputs root: dir_ or Options::outputs_root
  pid_t pid_{-1};
  std::optional<int> exit_status_;
};

}  // namespace usard::testing
