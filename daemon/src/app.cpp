#include "usard/daemon/app.hpp"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <thread>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "usard/daemon/config.hpp"
#include "usard/daemon/daemon.hpp"
#include "usard/daemon/notifier.hpp"

#ifndef USARD_VERSION
#define USARD_VERSION "unknown"
#endif

namespace usard::daemon {
namespace {

// sysexits.h codes; usard --help and the README list them.
constexpr int kExitSoftware = 70;     // EX_SOFTWARE: an internal error
constexpr int kExitIo = 74;           // EX_IOERR: the outputs or the recording could not be written
constexpr int kExitUnavailable = 69;  // EX_UNAVAILABLE: a required device is missing, or the socket is taken
constexpr int kExitUsage = 64;        // EX_USAGE: a bad command line

constexpr const char* kExitCodesHelp =
    "Exit status:\n"
    "  0   the mission ended, or a signal or request stopped the daemon, and every output was written\n"
    "  64  bad command line (EX_USAGE)\n"
    "  69  a required device is missing, or another daemon answers on the socket (EX_UNAVAILABLE)\n"
    "  70  internal error (EX_SOFTWARE)\n"
    "  74  an output or the --record file could not be written (EX_IOERR)\n"
    "  78  the configuration or the scenario is invalid (EX_CONFIG)\n"
    "Signals:\n"
    "  SIGTERM, SIGINT  save every output and exit\n"
    "  SIGHUP           save every output and go on (the configuration is not reloaded: restart to apply it)\n"
    "  SIGUSR1          save every output and go on\n";
constexpr auto kReadyTimeout = std::chrono::seconds(10);

void setUpLogging(const std::string& level) {
  auto logger = spdlog::stderr_color_mt("usard");
  // Under systemd the journal adds time and unit; elsewhere we add the time.
  const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;  // NOLINT(concurrency-mt-unsafe): start-up
  logger->set_pattern(journal ? "%l: %v" : "%H:%M:%S.%e %^%l%$ %v");
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

int reportConfigIssues(const std::vector<ConfigIssue>& issues) {
  for (const auto& issue : issues) std::cerr << "usard: " << issue.format() << "\n";
  std::cerr << "usard: configuration rejected (" << issues.size() << (issues.size() == 1 ? " problem" : " problems")
            << "); exiting with status " << kExitConfigError << "\n";
  return kExitConfigError;
}

struct Overrides {
  std::optional<double> speed;
  std::optional<double> duration_s;
  std::optional<std::uint64_t> seed;
  std::optional<std::string> outputs;
  std::optional<std::string> socket;
  std::optional<std::string> record;
  std::optional<std::string> replay;
  std::optional<std::string> log_level;
  bool fresh{false};
  bool real_time_merge{false};
};

std::vector<ConfigIssue> applyOverrides(DaemonConfig& c, const Overrides& o) {
  std::vector<ConfigIssue> issues;
  auto bad = [&](const std::string& key, const std::string& msg) {
    issues.push_back({"command line", 0, 0, key, msg});
  };
  if (o.speed) {
    if (c.mode != RunMode::kSimulated) {
      bad("--speed", "only simulated mode has a speed");
    } else if (!(*o.speed >= 0.0 && *o.speed <= 1000.0)) {
      bad("--speed", "must be in [0, 1000] (0 = as fast as possible)");
    } else {
      c.simulation.speed = *o.speed;
    }
  }
  if (o.duration_s) {
    if (c.mode != RunMode::kSimulated) {
      bad("--duration", "only simulated mode has a mission length");
    } else if (!(*o.duration_s >= 0.0)) {
      bad("--duration", "must be >= 0 (0 = no end)");
    } else {
      c.simulation.duration_s = *o.duration_s;
    }
  }
  if (o.seed) c.simulation.seed = *o.seed;
  if (o.real_time_merge) c.simulation.real_time_merge = true;
  if (c.mode == RunMode::kSimulated && c.simulation.real_time_merge && c.simulation.speed <= 0.0) {
    bad(o.real_time_merge ? "--real-time-merge" : "simulation.merge",
        "real-time merging needs a paced clock: speed > 0 (0 runs as fast as possible)");
  }
  if (o.fresh) c.world_model.resume = false;
  if (o.outputs) c.outputs.directory = *o.outputs;
  if (o.socket) c.status.socket = *o.socket;
  if (o.record) c.outputs.record_path = *o.record;
  if (o.replay && o.record &&
      std::filesystem::weakly_canonical(*o.replay) == std::filesystem::weakly_canonical(*o.record)) {
    bad("--record", "must not be the file --replay reads");
  }
  if (o.replay) {
    for (hal::DeviceOptions* d : std::initializer_list<hal::DeviceOptions*>{
             &c.laser, &c.visual_camera, &c.thermal_camera, &c.imu, &c.wheel_encoders}) {
      d->backend = "replay";
      d->endpoint = *o.replay;
      d->required = true;  // a recording that cannot be read is no mission to run
    }
  }
  if (o.log_level) c.log_level = *o.log_level;
  return issues;
}

}  // namespace

int runUsard(int argc, char** argv) {
  CLI::App cli{"usard: world-model daemon for urban search-and-rescue robots"};
  std::string config_path = "/etc/usard/usard.yaml";
  std::string check_path;
  Overrides o;
  cli.add_option("-c,--config", config_path, "config file")->capture_default_str();
  cli.add_option("--check-config", check_path, "validate FILE and exit (0: valid, 78: invalid)");
  cli.add_option("--speed", o.speed, "simulated mode: times real time (0 = as fast as possible)");
  cli.add_option("--duration", o.duration_s, "simulated mode: mission length in seconds (0 = no end)");
  cli.add_option("--seed", o.seed, "simulated mode: random seed");
  cli.add_option("--outputs", o.outputs, "output directory");
  cli.add_option("--socket", o.socket, "status socket path");
  cli.add_option("--record", o.record, "record every raw device sample into FILE (a ROS1 bag)");
  cli.add_option("--replay", o.replay,
                 "every device replays FILE (a usard recording or another ROS1 bag) instead of its backend");
  cli.add_flag("--real-time-merge", o.real_time_merge,
               "simulated mode: fuse the streams as on the robot (simulation.merge: real_time; needs --speed > 0)");
  cli.add_flag("--fresh", o.fresh,
               "start a new mission: do not resume the world model an earlier run of this mission left in the "
               "state folder");
  cli.add_option("--log-level", o.log_level, "trace, debug, info, warn or error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  cli.set_version_flag("--version", std::string("usard ") + USARD_VERSION);
  cli.footer(kExitCodesHelp);
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = cli.exit(e);
    return rc == 0 ? 0 : kExitUsage;
  }

  if (!check_path.empty()) {
    auto checked = loadConfigFile(check_path);
    if (!checked) return reportConfigIssues(checked.error());
    // The command line is part of what would run: --speed -1 is no more
    // valid here than in a real start.
    if (auto issues = applyOverrides(*checked, o); !issues.empty()) return reportConfigIssues(issues);
    std::cout << check_path << ": valid (version " << checked->version << ", mode "
              << (checked->mode == RunMode::kSimulated ? "sim" : "real") << ")\n";
    return 0;
  }

  auto loaded = loadConfigFile(config_path);
  if (!loaded) return reportConfigIssues(loaded.error());
  DaemonConfig config = std::move(*loaded);
  if (auto issues = applyOverrides(config, o); !issues.empty()) return reportConfigIssues(issues);

  setUpLogging(config.log_level);

  // Signals are taken synchronously by this thread only; every thread
  // started below inherits the blocked mask.
  // SIGHUP (a closed terminal, or systemctl reload) and SIGUSR1 save and go
  // on instead of killing the daemon with the mission unsaved.
  sigset_t signals;
  sigemptyset(&signals);
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGUSR1}) sigaddset(&signals, sig);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a client that hangs up must not kill us
  std::signal(SIGXFSZ, SIG_IGN);  // a file-size limit fails the write (EFBIG), reported like a full disk

  const auto exitCodeFor = [](Error::Code code) {
    switch (code) {
      case Error::Code::kConfig:
      case Error::Code::kNotSupported: return kExitConfigError;
      case Error::Code::kIo: return kExitIo;  // e.g. --record cannot create its file
      case Error::Code::kUnavailable: return kExitUnavailable;
      default: return kExitSoftware;
    }
  };
  auto created = Daemon::create(config);
  if (!created) {
    spdlog::error("{}", created.error().message);
    return exitCodeFor(created.error().code);
  }
  Daemon& daemon = **created;
  if (auto started = daemon.start(); !started) {
    spdlog::error("cannot start: {}", started.error().message);
    daemon.stop();
    daemon.discardRun();  // a failed start leaves no empty run folder behind
    return exitCodeFor(started.error().code);
  }
  spdlog::info("usard {} started in {} mode from {}", USARD_VERSION,
               config.mode == RunMode::kSimulated ? "simulated" : "real", config.source_file);
  spdlog::info("status socket: {}", daemon.socketPath());
  spdlog::info("outputs: {} (run {}; {}/latest names the newest run)", daemon.outputDirectory(), daemon.runId(),
               daemon.outputRoot());
  if (config.mode == RunMode::kSimulated) {
    spdlog::info("scenario {} seed {} speed {} mission {}", config.simulation.scenario, config.simulation.seed,
                 config.simulation.speed,
                 config.simulation.duration_s > 0 ? fmt::format("{} s", config.simulation.duration_s) : "endless");
  }

  Notifier notifier;
  const auto ready_deadline = std::chrono::steady_clock::now() + kReadyTimeout;
  while (!daemon.devicesUp() && std::chrono::steady_clock::now() < ready_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (const auto missing = daemon.missingRequiredDevices(); !missing.empty()) {
    for (const auto& m : missing) spdlog::error("required device missing: {}", m);
    spdlog::error("cannot start: {} required device(s) missing (devices.<name>.required in {})", missing.size(),
                  config.source_file);
    daemon.stop();
    daemon.discardRun();
    return kExitUnavailable;
  }
  notifier.ready();
  spdlog::info("ready{}", daemon.devicesUp() ? "" : " (some devices have not answered yet)");

  const auto watchdog = notifier.watchdogInterval();
  auto next_watchdog = std::chrono::steady_clock::now();
  auto next_status = std::chrono::steady_clock::now();
  std::uint64_t last_iterations = daemon.fusionIterations();
  bool mission_logged = false;
  std::string reason = "stopped";
  const auto autosave_period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(config.outputs.autosave_period_s));
  auto next_autosave = std::chrono::steady_clock::now() + autosave_period;
  while (true) {
    timespec wait{0, 100'000'000};
    siginfo_t info{};
    const int sig = sigtimedwait(&signals, &info, &wait);
    if (sig == SIGINT || sig == SIGTERM) {
      reason = fmt::format("{} from pid {}", sig == SIGINT ? "SIGINT" : "SIGTERM", info.si_pid);
      break;
    }
    if (sig == SIGHUP || sig == SIGUSR1) {
      const char* name = sig == SIGHUP ? "SIGHUP" : "SIGUSR1";
      spdlog::info("{} from pid {}: saving every output and going on{}", name, info.si_pid,
                   sig == SIGHUP ? " (the configuration is not reloaded: restart usard to apply changes)" : "");
      (void)daemon.saveOutputs(name);
    }
    daemon.watchHealth();
    daemon.saveMapStateIfDue();
    if (daemon.shutdownRequested()) {
      reason = "shutdown request";
      break;
    }
    if (daemon.missionComplete() && !mission_logged) {
      mission_logged = true;
      spdlog::info("mission complete: {}", daemon.missionSummary());
      if (config.simulation.exit_at_mission_end) {
        reason = "mission end";
        break;
      }
      // The outputs now, not only at shutdown, which may be hours away.
      (void)daemon.saveOutputs("mission end");
      spdlog::info("at_mission_end is keep-running: serving status until stopped");
    }
    const auto now = std::chrono::steady_clock::now();
    if (config.outputs.autosave_period_s > 0 && now >= next_autosave) {
      (void)daemon.saveOutputs("autosave");
      next_autosave = std::chrono::steady_clock::now() + autosave_period;
    }
    if (watchdog && now >= next_watchdog) {
      // Ping only if the fusion loop went round since the last ping: a hung
      // pipeline must make systemd restart us.
      const std::uint64_t iterations = daemon.fusionIterations();
      if (iterations != last_iterations) notifier.watchdog();
      last_iterations = iterations;
      next_watchdog = now + *watchdog / 2;
    }
    if (now >= next_status) {
      daemon.sampleCpuLoad();
      notifier.status(daemon.statusLine());
      next_status = now + std::chrono::seconds(1);
    }
  }

  spdlog::info("shutting down ({}): {}", reason, daemon.missionSummary());
  notifier.stopping();
  daemon.stop();
  const Daemon::SaveReport saved = daemon.saveOutputs("shutdown");
  for (const auto& f : saved.written) spdlog::info("wrote {}", f);
  if (!saved.ok()) {
    spdlog::error("{} outputs not saved", saved.failed.size());
    return kExitIo;
  }
  spdlog::info("exit");
  return 0;
}

}  // namespace usard::daemon
