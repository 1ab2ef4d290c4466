#include "usard/daemon/daemon.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>
#include <limits>
#include <numbers>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "usard/core/state/input_consistency.hpp"
#include "usard/daemon/detection_log.hpp"
#include "usard/daemon/detection_stage.hpp"
#include "usard/daemon/device_runner.hpp"
#include "usard/daemon/fusion.hpp"
#include "usard/daemon/map_export.hpp"
#include "usard/daemon/map_state.hpp"
#include "usard/daemon/persistence.hpp"
#include "usard/daemon/poi_report.hpp"
#include "usard/daemon/recorder.hpp"
#include "usard/daemon/snapshot.hpp"
#include "usard/daemon/status_protocol.hpp"
#include "usard/daemon/status_server.hpp"
#include "usard/daemon/task_pool.hpp"
#include "usard/daemon/trajectory_log.hpp"
#include "usard/daemon/world_model_journal.hpp"
#include "usard/drivers/driver_backends.hpp"
#include "usard/hal/backend_registry.hpp"
#include "usard/hal/clock.hpp"
#include "usard/hal/replay/replay_backends.hpp"
#include "usard/hal/sim/sim_backends.hpp"
#include "usard/hal/sim/truth.hpp"

#ifndef USARD_VERSION
#define USARD_VERSION "unknown"
#endif

namespace usard::daemon {

namespace {
std::string firstPathOf(const char* env) {
  const char* v = std::getenv(env);  // NOLINT(concurrency-mt-unsafe): read once at start-up
  if (v == nullptr || *v == '\0') return {};
  std::string s(v);
  return s.substr(0, s.find(':'));  // systemd lists several directories separated by ':'
}

std::size_t trajectoryCapacity(const DaemonConfig& c) {
  const double hours = c.mode == RunMode::kSimulated && c.simulation.duration_s > 0 ? c.simulation.duration_s / 3600.0
                                                                                    : c.outputs.max_mission_hours;
  return static_cast<std::size_t>(std::ceil(hours * 3600.0 * c.outputs.trajectory_rate_hz)) + 16;
}

std::unique_ptr<hal::Clock> makeClock(const DaemonConfig& c) {
  if (c.mode == RunMode::kSimulated) return std::make_unique<hal::SimClock>(c.simulation.speed);
  return std::make_unique<hal::MonotonicClock>();
}

double finiteOr(double v, double fallback) {
  return std::isfinite(v) ? v : fallback;
}

/// A streaming device that has sent nothing for five periods (at least
/// half a second) is reported as stalled.
hal::DeviceState reportedState(const hal::DeviceHealth& h, double rate_hz, TimePoint now) {
  const hal::DeviceState state = h.state.load(std::memory_order_relaxed);
  if (state != hal::DeviceState::kStreaming || rate_hz <= 0) return state;
  const double age = toSeconds(now - timeFromNanos(h.last_sample_arrival_ns.load(std::memory_order_relaxed)));
  return age > std::max(0.5, 5.0 / rate_hz) ? hal::DeviceState::kStalled : state;
}
}  // namespace

std::string resolveOutputDirectory(const DaemonConfig& config) {
  if (!config.outputs.directory.empty()) return config.outputs.directory;
  if (auto state = firstPathOf("STATE_DIRECTORY"); !state.empty()) return state;
  return "/var/lib/usard";
}

std::string resolveSocketPath(const DaemonConfig& config, const std::string& output_directory) {
  if (!config.status.socket.empty()) return config.status.socket;
  if (auto runtime = firstPathOf("RUNTIME_DIRECTORY"); !runtime.empty()) return runtime + "/usard.sock";
  return (std::filesystem::path(output_directory) / "usard.sock").string();
}

/// One row of the device table in the status reply.
struct DeviceEntry {
  std::string name;
  const hal::DeviceOptions* options;
  hal::DeviceHealth* health;
  std::function<RingStats()> queue;
};

struct Daemon::Parts {
  std::shared_ptr<const hal::sim::SimWorld> sim_world;  ///< the ground truth of a simulated run
  Duration truth_horizon{};

  explicit Parts(const DaemonConfig& c)
      : config(c),
        output_root(resolveOutputDirectory(c)),
        socket_path(resolveSocketPath(c, output_root)),
        clock(makeClock(c)),
        laser_stream(c.laser.queue_capacity, fusion_bell),
        imu_stream(c.imu.queue_capacity, fusion_bell),
        wheel_stream(c.wheel_encoders.queue_capacity, fusion_bell),
        detection_stream(64, fusion_bell),
        visual_exchange(c.visual_camera.queue_capacity,
                        static_cast<std::size_t>(c.visual_camera.width * c.visual_camera.height * 3), detection_bell),
        thermal_exchange(c.thermal_camera.queue_capacity,
                         static_cast<std::size_t>(c.thermal_camera.width * c.thermal_camera.height * 2),
                         detection_bell),
        laser_pub(hal::DeviceId::fromString(c.laser.id), laser_stream, laser_health, *clock, c.laser.rate_hz),
        imu_pub(hal::DeviceId::fromString(c.imu.id), imu_stream, imu_health, *clock, c.imu.rate_hz),
        wheel_pub(hal::DeviceId::fromString(c.wheel_encoders.id), wheel_stream, wheel_health, *clock,
                  c.wheel_encoders.rate_hz),
        visual_pub(hal::DeviceId::fromString(c.visual_camera.id), visual_exchange, visual_health, *clock,
                   c.visual_camera.rate_hz, hal::PixelFormat::kRgb8, c.visual_camera.width, c.visual_camera.height),
        thermal_pub(hal::DeviceId::fromString(c.thermal_camera.id), thermal_exchange, thermal_health, *clock,
                    c.thermal_camera.rate_hz, hal::PixelFormat::kY16, c.thermal_camera.width, c.thermal_camera.height),
        detection_pub(hal::DeviceId::fromString("detector"), detection_stream, detector_health, *clock,
                      c.visual_camera.rate_hz + c.thermal_camera.rate_hz),
        trajectory(trajectoryCapacity(c)) {
    detector_options.backend = "cpu";
    detector_options.id = "detector";
    // A batch per thermal frame, and one per visual frame the people
    // detector takes.
    const auto& people = c.detection.people;
    const double people_hz = !people.enabled          ? 0.0
                             : people.max_rate_hz > 0 ? std::min(people.max_rate_hz, c.visual_camera.rate_hz)
                                                      : c.visual_camera.rate_hz;
    detector_options.rate_hz = c.thermal_camera.rate_hz + people_hz;
    detector_options.queue_capacity = 64;
  }

  DaemonConfig config;
  std::string output_root;
  std::string output_dir;  ///< this run's folder, <root>/runs/<run_id>, made by start()
  std::string run_id;
  std::string started_utc;  ///< wall-clock start, ISO 8601
  std::chrono::system_clock::time_point started_system{};
  double started_clock_s{0.0};  ///< the daemon's clock then (pois.csv turns object times into wall time)
  bool created_root{false};
  std::optional<std::filesystem::path> previous_latest;  ///< where `latest` pointed before this run
  std::string socket_path;
  std::unique_ptr<hal::Clock> clock;
  hal::BackendRegistry registry;
  hal::Doorbell fusion_bell;
  hal::Doorbell detection_bell;

  hal::DeviceHealth laser_health, visual_health, thermal_health, imu_health, wheel_health, detector_health;
  hal::SensorStream<hal::LaserScan> laser_stream;
  hal::SensorStream<hal::ImuSample> imu_stream;
  hal::SensorStream<hal::WheelEncoderSample> wheel_stream;
  hal::SensorStream<hal::DetectionBatch> detection_stream;
  hal::FrameExchange visual_exchange;
  hal::FrameExchange thermal_exchange;

  hal::LaserScanner::Publisher laser_pub;
  hal::Imu::Publisher imu_pub;
  hal::WheelEncoders::Publisher wheel_pub;
  hal::VisualCamera::Publisher visual_pub;
  hal::ThermalCamera::Publisher thermal_pub;
  hal::SensorPublisher<hal::DetectionBatch> detection_pub;
  hal::DeviceOptions detector_options;

  SharedSnapshots<FusionSnapshot> snapshots{FusionSnapshot::reserved()};
  TrajectoryLog trajectory;
  std::vector<std::unique_ptr<DeviceRunner>> runners;
  std::unique_ptr<DetectionStage> detection;
  std::unique_ptr<LoopClosureWorker> loop_closure;
  std::unique_ptr<Fusion> fusion;
  std::unique_ptr<StatusServer> server;
  std::unique_ptr<Recorder> recorder;
  std::jthread recorder_thread;
  std::unique_ptr<DetectionLog> detection_log;  ///< detections.jsonl (world model on)
  std::jthread detection_log_thread;
  std::unique_ptr<WorldModelJournal> journal;  ///< <outputs>/state (world model and journal on)
  std::jthread journal_thread;
  std::string resumed;    ///< what a start resumed, for the status
  std::string state_dir;  ///< <outputs>/state once the journal is open
  /// The robot's pose for a map state: none while relocalising (the pose is
  /// a guess, and nothing new is mapped). The lease is held only briefly.
  std::optional<Pose2D> mapStatePose() const {
    const auto snapshot = snapshots.read();
    if (snapshot->localization == FusionSnapshot::Localization::kRelocalizing) return std::nullopt;
    return snapshot->pose.pose;
  }
  double next_map_state_s{0.0};  ///< clock time of the next map state
  int state_lock{-1};            ///< flock on <outputs>/state/world-model.lock, held for the process's life
  std::vector<std::jthread> device_threads;
  std::jthread detection_thread;
  std::jthread fusion_thread;
  std::jthread loop_closure_thread;
  std::vector<DeviceEntry> devices;

  std::chrono::steady_clock::time_point started_wall{std::chrono::steady_clock::now()};
  std::mutex save_mutex;          // one save at a time
  mutable std::mutex note_mutex;  // guards the notes below
  std::string last_save_error;
  std::string last_save_time;
  std::string last_save_utc;
  std::vector<std::string> last_failed_files;
  std::uint64_t saves{0};
  std::uint64_t failed_saves{0};

  Status createRunFolder();
  /// The world model's journal in <outputs>/state: resumes the same
  /// mission's objects, starts its thread.
  Status openJournal();

  /// What each device did during the mission (main thread: watchHealth).
  struct DeviceRecord {
    hal::DeviceState state{hal::DeviceState::kStopped};
    FaultMode fault{FaultMode::kNone};
    std::uint64_t errors{0}, drops{0}, overflows{0}, reconnects{0};
    std::uint32_t stalls{0};
    double stalled_s{0.0};
    TimePoint stalled_since{};
    TimePoint counters_logged{};
    std::vector<std::string> incidents;  ///< faults in words, for the end-of-mission line
  };
  std::vector<DeviceRecord> records;  ///< by index into `devices`
  std::array<std::uint64_t, 4> ekf_gated_seen{};
  std::array<bool, 3> suspect_seen{};
  std::vector<std::string> suspect_incidents;
  std::uint64_t reanchors_seen{0};
  std::uint64_t late_seen{0};
  FusionSnapshot::Localization localization_seen{FusionSnapshot::Localization::kOff};
  mutable std::mutex records_mutex;  ///< the status thread reads `records` for the status
  std::atomic<double> cpu_load{0.0};
  double last_cpu_s{0.0};
  std::chrono::steady_clock::time_point last_cpu_wall{std::chrono::steady_clock::now()};
};

Daemon::Daemon(std::unique_ptr<Parts> parts) : parts_(std::move(parts)) {}

Daemon::~Daemon() {
  stop();
}

Expected<std::unique_ptr<Daemon>> Daemon::create(const DaemonConfig& requested) {
  // spdlog makes its registry on first use: make it here, before any of our
  // threads logs, whoever embeds the daemon (usard sets its logger up first).
  (void)spdlog::default_logger_raw();
  auto parts = std::make_unique<Parts>(requested);
  Parts& p = *parts;
  // The device table and the backends keep pointers into the options: they
  // must be the daemon's own copy, not the caller's (ASan caught a test's
  // temporary config read after it was gone).
  const DaemonConfig& config = p.config;

  hal::sim::SimContext sim;
  if (config.simulation.scenario_file) {
    // Ground truth for the whole mission, or an hour of an endless run.
    const Duration horizon = config.mode == RunMode::kSimulated && config.simulation.duration_s > 0
                                 ? durationFromSeconds(config.simulation.duration_s + 1.0)
                                 : Duration(std::chrono::hours(1));
    auto world = hal::sim::SimWorld::fromScenario(*config.simulation.scenario_file, horizon, *config.robot);
    if (!world) return fail(world.error());
    sim.world = std::make_shared<const hal::sim::SimWorld>(std::move(*world));
    sim.faults = config.simulation.scenario_file->faults;
    sim.fault_horizon = horizon;
  } else {
    auto world = hal::sim::SimWorld::fromScenarioName(config.simulation.scenario, *config.robot);
    if (!world) return fail(world.error());
    sim.world = std::make_shared<const hal::sim::SimWorld>(std::move(*world));
  }
  sim.seed = config.simulation.seed;
  if (config.mode == RunMode::kSimulated && config.simulation.duration_s > 0) {
    sim.mission_end = TimePoint{} + durationFromSeconds(config.simulation.duration_s);
  }
  // A run whose devices all replay recordings has no ground truth to write.
  const bool any_sim_device = config.laser.backend == "sim" || config.visual_camera.backend == "sim" ||
                              config.thermal_camera.backend == "sim" || config.imu.backend == "sim" ||
                              config.wheel_encoders.backend == "sim";
  if (config.mode == RunMode::kSimulated && any_sim_device) {
    p.sim_world = sim.world;
    p.truth_horizon = config.simulation.duration_s > 0 ? durationFromSeconds(config.simulation.duration_s)
                                                       : Duration(std::chrono::hours(1));
  }
  hal::sim::registerSimBackends(p.registry, sim);
  drivers::registerDriverBackends(p.registry);
  hal::replay::registerReplayBackends(p.registry, hal::replay::makeReplayContext());

  auto add = [&](const std::string& name, auto created, const hal::DeviceOptions& options, hal::DeviceHealth& health,
                 std::function<RingStats()> queue) -> Status {
    if (!created) return fail(Error::config("devices." + name + ": " + created.error().message));
    p.runners.push_back(std::make_unique<DeviceRunner>(name, std::move(*created), health));
    p.devices.push_back({name, &options, &health, std::move(queue)});
    return {};
  };
  Status ok = add("laser", p.registry.create<hal::LaserScanner>(config.laser, p.laser_pub), config.laser,
                  p.laser_health, [&p] { return p.laser_stream.ring.stats(); });
  if (ok) {
    ok = add("visual_camera", p.registry.create<hal::VisualCamera>(config.visual_camera, p.visual_pub),
             config.visual_camera, p.visual_health, [&p] { return p.visual_exchange.stats(); });
  }
  if (ok) {
    ok = add("thermal_camera", p.registry.create<hal::ThermalCamera>(config.thermal_camera, p.thermal_pub),
             config.thermal_camera, p.thermal_health, [&p] { return p.thermal_exchange.stats(); });
  }
  if (ok) {
    ok = add("imu", p.registry.create<hal::Imu>(config.imu, p.imu_pub), config.imu, p.imu_health,
             [&p] { return p.imu_stream.ring.stats(); });
  }
  if (ok) {
    ok = add("wheel_encoders", p.registry.create<hal::WheelEncoders>(config.wheel_encoders, p.wheel_pub),
             config.wheel_encoders, p.wheel_health, [&p] { return p.wheel_stream.ring.stats(); });
  }
  if (!ok) return fail(ok.error());
  if (!config.outputs.record_path.empty()) {
    Recorder::Options ro;
    ro.path = config.outputs.record_path;
    ro.description = fmt::format("usard {} config {} mode {} scenario {} seed {}", USARD_VERSION, config.source_file,
                                 config.mode == RunMode::kSimulated ? "sim" : "real", config.simulation.scenario,
                                 config.simulation.seed);
    ro.ticks_per_revolution = config.wheel_encoders.ticks_per_revolution;
    ro.visual_frame_bytes = p.visual_pub.frameBytes();
    ro.thermal_frame_bytes = p.thermal_pub.frameBytes();
    auto recorder = Recorder::create(ro, *p.clock);
    if (!recorder) return fail(recorder.error());
    p.recorder = std::move(*recorder);
    p.laser_pub.setTap(&p.recorder->laserTap());
    p.imu_pub.setTap(&p.recorder->imuTap());
    p.wheel_pub.setTap(&p.recorder->wheelTap());
    p.visual_pub.setTap(&p.recorder->visualTap());
    p.thermal_pub.setTap(&p.recorder->thermalTap());
  }
  p.devices.push_back(
      {"detector", &p.detector_options, &p.detector_health, [&p] { return p.detection_stream.ring.stats(); }});

  p.detection =
      std::make_unique<DetectionStage>(p.visual_exchange, p.thermal_exchange, p.detection_pub, config.detection,
                                       config.visual_camera, config.thermal_camera, p.detection_bell);
  if (p.detection->peopleDetector().enabled) p.detector_options.backend = p.detection->peopleDetector().backend;
  if (config.slam.enabled && config.slam.loop_closure && !config.slam.localization_only) {
    LoopClosureWorker::Options lc;
    lc.optimize_every_n_nodes = config.slam.optimize_every_n_nodes;
    // Every inserted scan is a node (one per update_distance_m of travel),
    // so search each of them.
    lc.graph.loop_node_stride = 1;
    p.loop_closure = std::make_unique<LoopClosureWorker>(lc);
  }
  p.fusion = std::make_unique<Fusion>(config, *p.clock,
                                      FusionInputs{p.wheel_stream, p.imu_stream, p.laser_stream, p.detection_stream},
                                      p.fusion_bell, p.snapshots, p.trajectory, p.loop_closure.get());
  return std::unique_ptr<Daemon>(new Daemon(std::move(parts)));
}

Status Daemon::start() {
  Parts& p = *parts_;
  if (auto made = p.createRunFolder(); !made) return made;
  publishRun();
  const auto socket_dir = std::filesystem::path(p.socket_path).parent_path();
  if (!socket_dir.empty()) {
    if (auto made = ensureDirectory(socket_dir.string()); !made) return made;
  }
  // The socket first: a second daemon is refused before it touches the
  // state folder. The world model resumes before anyone is answered.
  auto server =
      StatusServer::create(p.socket_path, p.config.status, [this](const StatusRequest& r) { return handle(r); });
  if (!server) return fail(server.error());
  p.server = std::move(*server);
  if (p.config.world_model.enabled && p.config.world_model.journal) {
    if (auto ok = p.openJournal(); !ok) {
      p.server->stop();
      return ok;
    }
  }
  p.server->start();

  if (p.loop_closure) {
    p.loop_closure_thread = std::jthread([&p](const std::stop_token& st) { p.loop_closure->run(st); });
  }
  if (p.config.world_model.enabled) {
    auto log = DetectionLog::create((std::filesystem::path(p.output_dir) / "detections.jsonl").string(),
                                    p.clock->isSimulated());
    if (!log) return fail(log.error());
    p.detection_log = std::move(*log);
    p.fusion->setHypothesisSink(p.detection_log.get());
    p.detection_log_thread = std::jthread([&p](const std::stop_token& st) {
      nameThisThread("usard-detlog");
      p.detection_log->run(st);
    });
  }
  if (p.recorder) {
    p.recorder_thread = std::jthread([&p](const std::stop_token& st) {
      nameThisThread("usard-record");
      p.recorder->run(st);
    });
  }
  p.fusion_thread = std::jthread([&p](const std::stop_token& st) {
    nameThisThread("usard-fusion");
    p.fusion->run(st);
  });
  p.detection_thread = std::jthread([&p](const std::stop_token& st) { p.detection->run(st); });
  for (auto& runner : p.runners) {
    p.device_threads.emplace_back([r = runner.get()](const std::stop_token& st) {
      // "usard-" and the device: usard-laser, usard-visual_cam, usard-imu, ...
      nameThisThread(("usard-" + r->name()).c_str());
      r->run(st);
    });
  }
  return {};
}

void Daemon::stop() {
  if (!parts_) return;
  Parts& p = *parts_;
  // Producers first, so nobody waits on a consumer that is gone.
  for (auto& t : p.device_threads) t.request_stop();
  p.detection_thread.request_stop();
  p.fusion_thread.request_stop();
  p.fusion_bell.ring();
  p.detection_bell.ring();
  for (auto& t : p.device_threads) {
    if (t.joinable()) t.join();
  }
  if (p.detection_thread.joinable()) p.detection_thread.join();
  if (p.fusion_thread.joinable()) p.fusion_thread.join();
  // The journal after fusion, its only producer: it writes what is queued and
  // a last snapshot; a simulated mission that ran to its end leaves the state
  // marked clean (a new start is a new mission).
  if (p.journal_thread.joinable()) {
    if (p.fusion && p.fusion->missionComplete()) p.journal->markCleanEnd();
    p.journal_thread.request_stop();
    p.journal_thread.join();
  }
  // The detection log after fusion, its only producer: it writes what is queued.
  if (p.detection_log_thread.joinable()) {
    p.detection_log_thread.request_stop();
    p.detection_log_thread.join();
  }
  // Loop closure last: it drains what fusion handed over, optimises once
  // more, and then holds the final graph for the map.
  if (p.loop_closure_thread.joinable()) {
    p.loop_closure_thread.request_stop();
    p.loop_closure->wake();
    p.loop_closure_thread.join();
  }
  p.device_threads.clear();
  // The recorder after every producer: it writes what is still queued, then
  // closes the bag.
  if (p.recorder_thread.joinable()) {
    p.recorder_thread.request_stop();
    p.recorder_thread.join();
  }
  // Stopped, not destroyed: a save from another thread may still read its
  // counters for the status.
  if (p.server) p.server->stop();
}

bool Daemon::devicesUp() const {
  for (const auto& r : parts_->runners) {
    if (!r->firstOpenAttempted()) return false;
  }
  return true;
}

std::vector<std::string> Daemon::missingRequiredDevices() const {
  std::vector<std::string> missing;
  const Parts& p = *parts_;
  for (std::size_t i = 0; i < p.runners.size(); ++i) {
    const DeviceRunner& r = *p.runners[i];
    const DeviceEntry& d = p.devices[i];
    if (!d.options->required) continue;
    if (!r.firstOpenAttempted()) {
      missing.push_back(
          fmt::format("{} ({} at {}): no answer to the first open", d.name, d.options->backend, d.options->endpoint));
    } else if (r.firstOpenFailed()) {
      missing.push_back(
          fmt::format("{} ({} at {}): {}", d.name, d.options->backend, d.options->endpoint, d.health->lastError()));
    }
  }
  return missing;
}

bool Daemon::missionComplete() const {
  return parts_->fusion->missionComplete();
}
std::uint64_t Daemon::fusionIterations() const {
  return parts_->fusion->iterations();
}
const std::string& Daemon::socketPath() const noexcept {
  return parts_->socket_path;
}
const std::string& Daemon::outputDirectory() const noexcept {
  return parts_->output_dir;
}
const std::string& Daemon::outputRoot() const noexcept {
  return parts_->output_root;
}
const std::string& Daemon::runId() const noexcept {
  return parts_->run_id;
}

namespace {
std::string utcText(std::chrono::system_clock::time_point t, const char* format) {
  const std::time_t secs = std::chrono::system_clock::to_time_t(t);
  std::tm utc{};
  gmtime_r(&secs, &utc);
  std::array<char, 40> text{};
  const std::size_t n = std::strftime(text.data(), text.size(), format, &utc);
  return {text.data(), n};
}

std::string isoUtc(std::chrono::system_clock::time_point t) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count() % 1000;
  return fmt::format("{}.{:03d}Z", utcText(t, "%Y-%m-%dT%H:%M:%S"), ms);
}
}  // namespace

namespace {
/// What makes a mission the same mission: a restart of it resumes its world
/// model, another one starts afresh.
std::string missionIdentity(const DaemonConfig& c) {
  if (c.mode != RunMode::kSimulated) return "real\n";
  // A replay's devices read a recording: that file is the mission.
  const std::string source =
      c.laser.backend == "replay" ? "replay " + c.laser.endpoint : "scenario " + c.simulation.scenario;
  return fmt::format("sim\n{}\nseed {}\n", source, c.simulation.seed);
}
}  // namespace

Status Daemon::Parts::openJournal() {
  const std::string dir = (std::filesystem::path(output_root) / "state").string();
  if (auto made = ensureDirectory(dir); !made) return made;
  // One daemon per state folder (two on one outputs root, each with its own
  // socket, would write one journal).
  const std::string lock_path = (std::filesystem::path(dir) / "world-model.lock").string();
  state_lock = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0640);
  if (state_lock < 0 || ::flock(state_lock, LOCK_EX | LOCK_NB) != 0) {
    return fail(Error::unavailable(fmt::format("{}: another usard uses this state folder ({})", lock_path,
                                               std::error_code(errno, std::generic_category()).message())));
  }
  const std::string identity_path = (std::filesystem::path(dir) / "world-model.mission").string();
  std::string previous;
  {
    std::ifstream in(identity_path);
    std::ostringstream text;
    text << in.rdbuf();
    previous = text.str();
  }
  const std::string identity = missionIdentity(config);
  RestoredState state = readWorldModelState(dir);
  for (const auto& w : state.warnings) spdlog::warn("world model state: {}", w);
  RestoredMap map = readMapState(dir);
  for (const auto& w : map.warnings) spdlog::warn("map state: {}", w);
  if (!config.world_model.resume) {
    if (!state.objects.empty()) spdlog::info("--fresh: a new mission; {} objects left behind", state.objects.size());
    state = {};
    map = {};
  } else if (state.clean_end || previous != identity) {
    if (!state.objects.empty() || map.map) {
      spdlog::info("world model state in {} is of {}: a new mission", dir,
                   state.clean_end ? "a mission that ended" : "another mission");
    }
    state = {};
    map = {};
  } else {
    if (!state.objects.empty()) {
      resumed = fmt::format("{} objects (version {}, {} journal records)", state.objects.size(), state.model_version,
                            state.journal_records);
    }
    if (map.map && (!config.slam.enabled || config.slam.localization_only)) {
      map = {};  // nothing maps on: a fixed map or no SLAM
    } else if (map.map && std::fabs(map.map->grid.resolution() - config.slam.resolution_m) > 1e-9) {
      spdlog::warn("map state: its resolution {} m is not slam.resolution_m {} m: not used", map.map->grid.resolution(),
                   config.slam.resolution_m);
      map = {};
    }
    if (map.map) {
      const slam::CellBox b = map.map->grid.bounds();
      resumed += fmt::format("{}a map of {:.1f} x {:.1f} m, saved at t = {:.1f} s with the robot at ({:.2f}, {:.2f})",
                             resumed.empty() ? "" : "; ", b.width() * map.map->grid.resolution(),
                             b.height() * map.map->grid.resolution(), map.map->time_s, map.map->robot_pose.x,
                             map.map->robot_pose.y);
    }
    if (!resumed.empty()) spdlog::warn("resuming the mission from {}: {}", dir, resumed);
  }
  if (auto ok = writeFileAtomically(identity_path, identity); !ok) return ok;
  JournalOptions o;
  o.directory = dir;
  o.fsync_period_s = config.world_model.journal_fsync_period_s;
  o.snapshot_period_s = config.world_model.snapshot_period_s;
  o.free_running = clock->isSimulated();
  auto journal_made = WorldModelJournal::create(o, state);
  if (!journal_made) return fail(journal_made.error());
  journal = std::move(*journal_made);
  fusion->attachJournal(journal.get(), state);
  if (map.map) {
    // Maps on from where the mission was, once the scans relocalise in it.
    if (loop_closure) loop_closure->setPriorMap(std::make_shared<const slam::LogOddsGrid>(map.map->grid));
    fusion->resumeMap(map.map->grid, map.map->robot_pose);
  }
  state_dir = dir;
  journal_thread = std::jthread([this](const std::stop_token& st) {
    nameThisThread("usard-journal");
    journal->run(st);
  });
  return {};
}

Status Daemon::Parts::createRunFolder() {
  namespace fs = std::filesystem;
  std::error_code ec;
  created_root = !fs::exists(output_root, ec);
  const fs::path runs = fs::path(output_root) / "runs";
  if (auto made = ensureDirectory(runs.string()); !made) return made;
  // The run id is the wall-clock start in UTC; a second run in the same
  // second gets -2, -3, ... mkdir decides, so two daemons never share one.
  const auto now = std::chrono::system_clock::now();
  const std::string stamp = utcText(now, "%Y%m%dT%H%M%SZ");
  for (int n = 1;; ++n) {
    const std::string id = n == 1 ? stamp : fmt::format("{}-{}", stamp, n);
    const fs::path dir = runs / id;
    if (::mkdir(dir.c_str(), 0750) == 0) {
      run_id = id;
      output_dir = dir.string();
      break;
    }
    if (errno != EEXIST || n >= 1000) {
      return fail(Error::io(fmt::format("cannot create the run folder '{}': {}", dir.string(),
                                        std::error_code(errno, std::generic_category()).message())));
    }
  }
  started_utc = isoUtc(now);
  started_system = now;
  started_clock_s = toSeconds(clock->now());
  const nlohmann::json run = {
      {"run_id", run_id},
      {"started_utc", started_utc},
      {"started_unix_s", std::chrono::duration<double>(now.time_since_epoch()).count()},
      {"version", USARD_VERSION},
      {"pid", static_cast<long>(::getpid())},
      {"config", config.source_file},
      {"mode", config.mode == RunMode::kSimulated ? "sim" : "real"},
      {"scenario", config.mode == RunMode::kSimulated ? nlohmann::json(config.simulation.scenario) : nullptr},
      {"seed", config.mode == RunMode::kSimulated ? nlohmann::json(config.simulation.seed) : nullptr},
  };
  return writeFileAtomically((fs::path(output_dir) / "run.json").string(), run.dump(2) + "\n");
}

void Daemon::publishRun() {
  namespace fs = std::filesystem;
  const Parts& p = *parts_;
  if (p.run_id.empty()) return;
  // A relative link, replaced atomically: a reader sees the old run or the new one.
  const fs::path root(p.output_root);
  const fs::path tmp = root / ".latest.tmp";
  std::error_code ec;
  const fs::path before = fs::read_symlink(root / "latest", ec);
  if (!ec) parts_->previous_latest = before;  // put back if this start fails
  fs::remove(tmp, ec);
  fs::create_directory_symlink(fs::path("runs") / p.run_id, tmp, ec);
  if (!ec) fs::rename(tmp, root / "latest", ec);
  if (ec) {
    fs::remove(tmp, ec);
    spdlog::warn("cannot point {} at this run: {} (the run is in {})", (root / "latest").string(), ec.message(),
                 p.output_dir);
  }
}

void Daemon::discardRun() {
  namespace fs = std::filesystem;
  Parts& p = *parts_;
  if (p.output_dir.empty()) return;
  std::error_code ec;
  const fs::path latest = fs::path(p.output_root) / "latest";
  if (fs::read_symlink(latest, ec) == fs::path("runs") / p.run_id) {
    fs::remove(latest, ec);
    if (p.previous_latest) fs::create_directory_symlink(*p.previous_latest, latest, ec);
  }
  fs::remove(fs::path(p.output_dir) / "run.json", ec);
  // Only what is empty: nothing another run or the operator put there.
  fs::remove(p.output_dir, ec);
  fs::remove(fs::path(p.output_root) / "runs", ec);
  if (p.created_root) fs::remove(p.output_root, ec);
}

void Daemon::sampleCpuLoad() {
  Parts& p = *parts_;
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return;
  const double cpu_s = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                       static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec) * 1e-6;
  const auto now = std::chrono::steady_clock::now();
  const double wall_s = std::chrono::duration<double>(now - p.last_cpu_wall).count();
  if (wall_s > 0.05) {
    p.cpu_load.store((cpu_s - p.last_cpu_s) / wall_s, std::memory_order_relaxed);
    p.last_cpu_s = cpu_s;
    p.last_cpu_wall = now;
  }
}

namespace {

/// Each motion input fusion leaves out, with why; null for a trusted one.
nlohmann::json suspectInputsJson(const FusionSnapshot& s) {
  nlohmann::json out = nlohmann::json::object();
  for (std::size_t i = 0; i < s.suspect.size(); ++i) {
    const auto name = std::string(state::toString(static_cast<state::MotionInput>(i)));
    out[name] = s.suspect[i] ? nlohmann::json(std::string(s.suspect_reason[i].data())) : nlohmann::json(nullptr);
  }
  return out;
}

/// When, by sample time, fusion saw each motion input fall silent or turn
/// suspect, and come back (null: never).
nlohmann::json inputHealthJson(const FusionSnapshot& s) {
  const auto when = [](double t) { return std::isnan(t) ? nlohmann::json(nullptr) : nlohmann::json(t); };
  nlohmann::json out = nlohmann::json::object();
  for (std::size_t i = 0; i < s.suspect.size(); ++i) {
    out[std::string(state::toString(static_cast<state::MotionInput>(i)))] = {
        {"silent", s.silent[i]},
        {"first_silent_s", when(s.first_silent_s[i])},
        {"resumed_s", when(s.resumed_s[i])},
        {"suspect", s.suspect[i]},
        {"suspicions", s.suspicions[i]},
        {"first_suspect_s", when(s.first_suspect_s[i])},
        {"trusted_again_s", when(s.trusted_again_s[i])}};
  }
  return out;
}

nlohmann::json lateByInputJson(const FusionSnapshot& s) {
  nlohmann::json late = nlohmann::json::object();
  for (std::size_t i = 0; i < s.late_by_input.size(); ++i) late[kFusionInputNames[i]] = s.late_by_input[i];
  return late;
}

// A real device's clock mapping; null for devices that have none.
nlohmann::json clockStatus(const hal::DeviceHealth& h) {
  const hal::ClockSource source = h.clock_source.load(std::memory_order_relaxed);
  if (source == hal::ClockSource::kNone) return nullptr;
  const double drift = h.clock_drift_ppm.load(std::memory_order_relaxed);
  return {{"source", std::string(hal::toString(source))},
          {"drift_ppm", std::isfinite(drift) ? nlohmann::json(drift) : nlohmann::json(nullptr)},
          {"jitter_ms", h.clock_jitter_ms.load(std::memory_order_relaxed)},
          {"latency_ms", h.clock_latency_ms.load(std::memory_order_relaxed)},
          {"jumps", h.clock_jumps.load(std::memory_order_relaxed)}};
}

template <typename PartsT>
nlohmann::json loopClosureJson(const PartsT& p, const FusionSnapshot& s) {
  if (!p.loop_closure) return {{"enabled", false}};
  const LoopClosureReport r = p.loop_closure->report();
  const RingStats nodes = p.loop_closure->nodeQueueStats();
  const RingStats submaps = p.loop_closure->submapQueueStats();
  return {
      {"enabled", true},
      {"nodes", r.graph.nodes},
      {"submaps", r.graph.submaps},
      {"loop_closures", r.graph.loop_closures},
      {"ambiguous_closures", r.graph.ambiguous_closures},
      {"rejected_closures", r.graph.rejected_closures},
      {"optimizations", r.graph.optimizations},
      {"last_optimization_ms", r.graph.last_optimization_s * 1e3},
      {"correction", {{"x_m", s.loop_correction.x}, {"y_m", s.loop_correction.y}, {"yaw_rad", s.loop_correction.yaw}}},
      {"corrections_applied", s.loop_corrections},
      {"queue",
       {{"nodes_pushed", nodes.pushed},
        {"nodes_dropped", nodes.overflows},
        {"node_capacity", nodes.capacity},
        {"submaps_pushed", submaps.pushed},
        {"submaps_dropped", submaps.overflows}}}};
}

const char* localizationName(FusionSnapshot::Localization l) {
  switch (l) {
    case FusionSnapshot::Localization::kOff: return "off";
    case FusionSnapshot::Localization::kInitializing: return "initializing";
    case FusionSnapshot::Localization::kTracking: return "tracking";
    case FusionSnapshot::Localization::kRelocalizing: return "relocalizing";
    case FusionSnapshot::Localization::kLost: return "lost";
    case FusionSnapshot::Localization::kDeadReckoning: return "dead-reckoning";
  }
  return "off";
}
}  // namespace

nlohmann::json Daemon::detectionJson() const {
  const DetectionStage& d = *parts_->detection;
  const DetectionStage::PeopleDetectorInfo& people = d.peopleDetector();
  nlohmann::json out = {{"visual_frames", d.visualFrames()}, {"thermal_frames", d.thermalFrames()}};
  if (!people.enabled) {
    out["people"] = {{"enabled", false}};
    return out;
  }
  out["people"] = {
      {"enabled", true},
      {"model", people.model},
      {"calibrated", people.calibrated},
      {"backend_requested", people.requested_backend},
      {"backend", people.backend},
      {"fallback_reason",
       people.fallback_reason.empty() ? nlohmann::json(nullptr) : nlohmann::json(people.fallback_reason)},
      {"frames", d.peopleFrames()},
      {"errors", d.peopleErrors()},
      {"last_frame_ms", d.lastPeopleSeconds() * 1e3},
  };
  return out;
}

nlohmann::json Daemon::poseJson() const {
  const auto snapshot = parts_->snapshots.read();
  const FusionSnapshot& s = *snapshot;
  const auto& c = s.pose.covariance;
  return {{"frame", "map"},
          {"time_s", toSeconds(s.fused_until)},
          {"x_m", s.pose.pose.x},
          {"y_m", s.pose.pose.y},
          {"yaw_rad", s.pose.pose.yaw},
          {"covariance", {c(0, 0), c(0, 1), c(0, 2), c(1, 0), c(1, 1), c(1, 2), c(2, 0), c(2, 1), c(2, 2)}},
          {"roll_rad", s.roll_rad},
          {"pitch_rad", s.pitch_rad},
          {"compass_heading_rad", s.compass_heading_rad},
          {"source", parts_->config.slam.enabled ? "EKF: IMU, compass, wheels, SLAM" : "wheel odometry"}};
}

namespace {
/// One world-model object for victims.json and hazmats.json.
nlohmann::json objectJson(const ObjectSummary& o) {
  nlohmann::json j = {
      {"id", o.id},
      {"state", worldmodel::objectStateName(o.state)},
      {"x_m", o.x_m},
      {"y_m", o.y_m},
      {"z_m", o.z_m},
      {"covariance_m2",
       {o.covariance[0], o.covariance[1], o.covariance[2], o.covariance[3], o.covariance[4], o.covariance[5]}},
      {"confidence", o.confidence},
      {"hits", {{"visual", o.hits[0]}, {"thermal", o.hits[1]}}},
      {"misses", {{"visual", o.misses[0]}, {"thermal", o.misses[1]}}},
      {"first_seen_s", o.first_seen_s},
      {"last_update_s", o.last_update_s},
  };
  if (o.object_class == worldmodel::ObjectClass::kHazmat) j["label"] = std::string(o.label.data());
  return j;
}
}  // namespace

namespace {
/// How many objects are in each state, by class.
nlohmann::json objectsByStateJson(const FusionSnapshot& s) {
  nlohmann::json out = nlohmann::json::object();
  const auto count = [](const ReservedVector<ObjectSummary>& list) {
    nlohmann::json by = nlohmann::json::object();
    for (auto state :
         {worldmodel::ObjectState::kPending, worldmodel::ObjectState::kActive, worldmodel::ObjectState::kInactive,
          worldmodel::ObjectState::kConfirmed, worldmodel::ObjectState::kDiscarded}) {
      by[std::string(worldmodel::objectStateName(state))] =
          std::count_if(list.begin(), list.end(), [state](const ObjectSummary& o) { return o.state == state; });
    }
    return by;
  };
  out["victims"] = count(s.victims);
  out["hazmats"] = count(s.hazmats);
  return out;
}

/// The object seen first most recently (null when there is none).
nlohmann::json newestObjectJson(const FusionSnapshot& s) {
  const ObjectSummary* newest = nullptr;
  for (const auto* list : {&s.victims, &s.hazmats}) {
    for (const ObjectSummary& o : *list) {
      if (newest == nullptr || o.first_seen_s > newest->first_seen_s) newest = &o;
    }
  }
  if (newest == nullptr) return nullptr;
  nlohmann::json j = objectJson(*newest);
  j["class"] = worldmodel::objectClassName(newest->object_class);
  return j;
}
}  // namespace

nlohmann::json Daemon::victimsJson() const {
  const auto snapshot = parts_->snapshots.read();
  const FusionSnapshot& s = *snapshot;
  nlohmann::json list = nlohmann::json::array();
  for (const ObjectSummary& v : s.victims) list.push_back(objectJson(v));
  return {{"frame", "map"}, {"victims", list}};
}

nlohmann::json Daemon::hazmatsJson() const {
  const auto snapshot = parts_->snapshots.read();
  const FusionSnapshot& s = *snapshot;
  nlohmann::json list = nlohmann::json::array();
  for (const ObjectSummary& h : s.hazmats) list.push_back(objectJson(h));
  return {{"frame", "map"}, {"hazmats", list}};
}

nlohmann::json Daemon::statusJson() const {
  const Parts& p = *parts_;
  const auto snapshot = p.snapshots.read();
  const FusionSnapshot& s = *snapshot;
  const TimePoint now = p.clock->now();
  // With loop closure the front end holds only its latest submaps; the
  // map is the finished submaps at their optimised poses.
  double map_width = s.map_width_m;
  double map_height = s.map_height_m;
  if (p.loop_closure) {
    const auto e = p.loop_closure->report().extent;
    map_width = e.max_x > e.min_x ? std::max(map_width, e.max_x - e.min_x) : map_width;
    map_height = e.max_y > e.min_y ? std::max(map_height, e.max_y - e.min_y) : map_height;
  }
  nlohmann::json devices = nlohmann::json::object();
  std::uint64_t total_overflows = 0;
  for (const auto& d : p.devices) {
    const hal::DeviceHealth& h = *d.health;
    const RingStats q = d.queue();
    const std::int64_t last = h.last_sample_arrival_ns.load(std::memory_order_relaxed);
    const std::uint64_t samples = h.samples.load(std::memory_order_relaxed);
    const std::uint64_t overflows = h.overflows.load(std::memory_order_relaxed);
    total_overflows += overflows;
    const hal::DeviceState state = reportedState(h, d.options->rate_hz, now);
    // The estimate only moves when a sample arrives: a stalled device would
    // keep showing its last rate.
    const double rate =
        state == hal::DeviceState::kStalled || state == hal::DeviceState::kError || state == hal::DeviceState::kStopped
            ? 0.0
            : h.rate_hz.load(std::memory_order_relaxed);
    devices[d.name] = {
        {"id", d.options->id},
        {"backend", d.options->backend},
        {"state", std::string(hal::toString(state))},
        {"injected_fault", std::string(toString(h.injected_fault.load(std::memory_order_relaxed)))},
        {"configured_rate_hz", d.options->rate_hz},
        {"rate_hz", rate},
        {"last_sample_age_s",
         samples == 0 ? nlohmann::json(nullptr) : nlohmann::json(std::max(0.0, toSeconds(now - timeFromNanos(last))))},
        {"samples", samples},
        {"errors", h.errors.load(std::memory_order_relaxed)},
        {"drops", h.drops.load(std::memory_order_relaxed)},
        {"overflows", overflows},
        {"reconnects", h.reconnects.load(std::memory_order_relaxed)},
        {"last_error", h.lastError()},
        {"device_info", h.deviceInfo()},
        {"clock", clockStatus(h)},
        {"queue", {{"capacity", q.capacity}, {"size", q.size}, {"overflows", q.overflows}}},
    };
  }
  {
    std::lock_guard lock(p.records_mutex);
    for (std::size_t i = 0; i < p.records.size() && i < p.devices.size(); ++i) {
      const auto& r = p.records[i];
      devices[p.devices[i].name]["mission"] = {
          {"stalls", r.stalls}, {"stalled_s", r.stalled_s}, {"incidents", r.incidents}};
    }
  }
  const auto uptime = std::chrono::duration<double>(std::chrono::steady_clock::now() - p.started_wall).count();
  nlohmann::json status = {
      {"version", USARD_VERSION},
      {"mode", p.config.mode == RunMode::kSimulated ? "sim" : "real"},
      {"uptime_s", uptime},
      {"clock",
       {{"now_s", toSeconds(now)},
        {"simulated", p.clock->isSimulated()},
        {"speed", p.config.mode == RunMode::kSimulated ? p.config.simulation.speed : 1.0}}},
      {"config", p.config.source_file},
      {"socket", p.socket_path},
      {"outputs", p.output_dir},
      {"run", {{"id", p.run_id}, {"started_utc", p.started_utc}, {"root", p.output_root}}},
      {"cpu_load", p.cpu_load.load(std::memory_order_relaxed)},
      {"devices", devices},
      {"recording", p.recorder ? p.recorder->status() : nlohmann::json(nullptr)},
      {"detection_log", p.detection_log ? p.detection_log->status() : nlohmann::json(nullptr)},
      {"journal", p.journal ? [&] {
         nlohmann::json j = p.journal->status();
         j["resumed"] = p.resumed;
         return j;
       }() : nlohmann::json(nullptr)},
      {"overflows_total", total_overflows},
      {"fusion",
       {{"fused_until_s", toSeconds(s.fused_until)},
        {"loop_iterations", s.loop_iterations},
        {"laser_scans", s.laser_scans},
        {"imu_samples", s.imu_samples},
        {"wheel_samples", s.wheel_samples},
        {"detection_batches", s.detection_batches},
        // Detections placed from the pose at their frame's time, those with
        // no pose there, and those their batch had no room for.
        {"detections_placed", s.detections_placed},
        {"detections_unplaced", s.detections_unplaced},
        {"detections_overflow", s.detections_overflow},
        {"late_samples", s.late_samples},
        {"late_by_input", lateByInputJson(s)},
        {"worst_lateness_ms", s.worst_lateness_ms},
        {"waiting_for",
         s.blocking_stream >= 0 ? nlohmann::json(kFusionInputNames[s.blocking_stream]) : nlohmann::json(nullptr)},
        {"nearest_obstacle_m", finiteOr(s.nearest_obstacle_m, -1.0)},
        {"hotspots_latest", s.latest_hotspots},
        {"hotspots_seen", s.hotspots_seen},
        {"people_latest", s.latest_people},
        {"people_seen", s.people_seen}}},
      {"detection", detectionJson()},
      {"pose", poseJson()},
      {"distance_travelled_m", s.distance_travelled_m},
      {"map",
       {{"built", s.map_updates > 0},
        {"resolution_m", p.config.slam.enabled ? nlohmann::json(p.config.slam.resolution_m) : nlohmann::json(nullptr)},
        {"width_m", map_width},
        {"height_m", map_height},
        {"extent", p.loop_closure ? "finished submaps at their optimised poses" : "the front end's map"},
        {"updates", s.map_updates}}},
      {"slam",
       {{"enabled", p.config.slam.enabled},
        {"localization", localizationName(s.localization)},
        {"match_score", s.match_score},
        {"searches", s.match_searches},
        {"slam_poses_gated", s.slam_poses_gated},
        {"scan_age_s", s.scan_age_s >= 0 ? nlohmann::json(s.scan_age_s) : nlohmann::json(nullptr)},
        {"suspect_inputs", suspectInputsJson(s)},
        {"input_health", inputHealthJson(s)},
        {"filter_reanchors", s.filter_reanchors},
        {"imu_attitude_frozen", s.attitude_frozen},
        {"unconfirmed_scans", s.unconfirmed_scans},
        {"filter_rejections",
         {{"imu_attitude", s.ekf_gated[0]},
          {"wheels", s.ekf_gated[1]},
          {"compass", s.ekf_gated[2]},
          {"slam_pose", s.ekf_gated[3]},
          {"compass_disturbed", s.compass_disturbed}}},
        {"front_end_ms_last", s.front_end_ms_last},
        {"forward_speed_m_s", s.forward_speed_m_s},
        {"yaw_rate_rad_s", s.yaw_rate_rad_s},
        {"gyro_bias_z_rad_s", s.gyro_bias_z_rad_s},
        {"localization_only", s.localization_only},
        {"map_resumed", s.map_resumed},
        {"map_relocalized_s",
         std::isnan(s.map_relocalized_s) ? nlohmann::json(nullptr) : nlohmann::json(s.map_relocalized_s)},
        {"loop_closure", loopClosureJson(p, s)}}},
      {"trajectory",
       {{"points", p.trajectory.size()}, {"capacity", p.trajectory.capacity()}, {"dropped", p.trajectory.dropped()}}},
      {"victims", s.victims.size()},
      {"hazmats", s.hazmats.size()},
      {"world_model",
       {{"enabled", p.config.world_model.enabled},
        {"version", s.world_model_version},
        {"frames", s.world_model_frames},
        {"hypotheses", s.world_model_hypotheses},
        {"distance_from",
         {{"laser", s.hypotheses_laser_distance},
          {"box_prior", s.hypotheses_box_distance},
          {"none", s.hypotheses_bearing_only}}},
        {"outcomes",
         [&s] {
           nlohmann::json o;
           for (std::size_t i = 0; i < s.hypothesis_outcomes.size(); ++i) {
             o[std::string(worldmodel::hypothesisOutcomeName(static_cast<worldmodel::HypothesisOutcome>(i)))] =
                 s.hypothesis_outcomes[i];
           }
           return o;
         }()},
        {"by_state", objectsByStateJson(s)},
        {"newest", newestObjectJson(s)},
        {"merges", s.world_model_merges},
        {"reanchors", s.world_model_reanchors},
        {"restored", s.world_model_restored},
        {"journal_version", s.world_model_journal_version},
        {"update_latency",
         [&s, &p] {
           const auto ms = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
           if (!(p.config.mode == RunMode::kReal || p.config.simulation.real_time_merge)) {
             return nlohmann::json{{"measured", false}, {"why", "a lockstep simulation delays placement on purpose"}};
           }
           return nlohmann::json{{"measured", true},
                                 {"samples", s.update_latency_samples},
                                 {"p50_ms", ms(s.update_latency_p50_ms)},
                                 {"p99_ms", ms(s.update_latency_p99_ms)},
                                 {"max_ms", ms(s.update_latency_max_ms)},
                                 {"detector_p50_ms", ms(s.detector_time_p50_ms)},
                                 {"detector_p99_ms", ms(s.detector_time_p99_ms)}};
         }()},
        {"object_list_growths", s.object_list_growths}}},
      {"mission_complete", s.mission_complete},
      {"status_server",
       p.server ? nlohmann::json{{"clients", p.server->counters().clients.load()},
                                 {"connections", p.server->counters().connections.load()},
                                 {"rejected_connections", p.server->counters().rejected_connections.load()},
                                 {"evicted_connections", p.server->counters().evicted_connections.load()},
                                 {"timed_out_connections", p.server->counters().timed_out_connections.load()},
                                 {"requests", p.server->counters().requests.load()},
                                 {"bad_requests", p.server->counters().bad_requests.load()}}
                : nlohmann::json(nullptr)},
  };
  {
    std::lock_guard lock(p.note_mutex);
    status["persistence"] = {{"last_error", p.last_save_error},
                             {"last_save", p.last_save_time},
                             {"last_save_utc", p.last_save_utc},
                             {"failed_files", p.last_failed_files},
                             {"saves", p.saves},
                             {"failed_saves", p.failed_saves},
                             {"autosave_period_s", p.config.outputs.autosave_period_s}};
  }
  return status;
}

std::string Daemon::statusLine() const {
  const Parts& p = *parts_;
  const auto snapshot = p.snapshots.read();
  const FusionSnapshot& s = *snapshot;
  std::string degraded;
  for (const auto& d : p.devices) {
    const auto state = reportedState(*d.health, d.options->rate_hz, p.clock->now());
    if (state == hal::DeviceState::kError || state == hal::DeviceState::kStalled) {
      degraded += fmt::format(" {} {}", d.name, hal::toString(state));
    }
  }
  return fmt::format("{} t={:.1f}s pose=({:.2f},{:.2f},{:.2f}) victims={} hazmats={}{}{}",
                     p.config.mode == RunMode::kSimulated ? "sim" : "real", toSeconds(s.fused_until), s.pose.pose.x,
                     s.pose.pose.y, s.pose.pose.yaw, s.victims.size(), s.hazmats.size(),
                     degraded.empty() ? " all devices ok" : " degraded:", degraded);
}

void Daemon::watchHealth() {
  Parts& p = *parts_;
  const TimePoint now = p.clock->now();
  const double t = toSeconds(now);
  std::lock_guard lock(p.records_mutex);
  p.records.resize(p.devices.size());
  for (std::size_t i = 0; i < p.devices.size(); ++i) {
    const DeviceEntry& d = p.devices[i];
    const hal::DeviceHealth& h = *d.health;
    Parts::DeviceRecord& r = p.records[i];
    const hal::DeviceState state = reportedState(h, d.options->rate_hz, now);
    if (state != r.state) {
      using S = hal::DeviceState;
      if (state == S::kStalled) {
        ++r.stalls;
        r.stalled_since = now;
        spdlog::warn("t={:.1f}s {}: stalled, no sample for {:.1f} s (configured {:.0f} Hz)", t, d.name,
                     toSeconds(now - timeFromNanos(h.last_sample_arrival_ns.load(std::memory_order_relaxed))),
                     d.options->rate_hz);
      } else if (state == S::kError) {
        spdlog::error("t={:.1f}s {}: failed: {}", t, d.name, h.lastError());
        r.incidents.push_back(fmt::format("failed at {:.1f} s: {}", t, h.lastError()));
      } else if (state == S::kStreaming && (r.state == S::kStalled || r.state == S::kError)) {
        spdlog::info("t={:.1f}s {}: streaming again", t, d.name);
      }
      if (r.state == S::kStalled) {
        const double gap = toSeconds(now - r.stalled_since);
        r.stalled_s += gap;
        r.incidents.push_back(fmt::format("stalled {:.1f}-{:.1f} s", t - gap, t));
      }
      r.state = state;
    }
    const FaultMode fault = h.injected_fault.load(std::memory_order_relaxed);
    if (fault != r.fault) {
      if (fault != FaultMode::kNone) {
        spdlog::warn("t={:.1f}s {}: injected fault '{}' begins", t, d.name, toString(fault));
        r.incidents.push_back(fmt::format("injected '{}' from {:.1f} s", toString(fault), t));
      } else {
        spdlog::info("t={:.1f}s {}: injected fault '{}' ends", t, d.name, toString(r.fault));
      }
      r.fault = fault;
    }
    // Counters at most once a second per device: a garbage fault at 40 Hz
    // gives a line a second with the count, not forty.
    const bool may_log_counters = now - r.counters_logged >= std::chrono::seconds(1);
    bool logged_counter = false;
    const auto grew = [&](const std::atomic<std::uint64_t>& counter, std::uint64_t& seen, const char* what) {
      const std::uint64_t v = counter.load(std::memory_order_relaxed);
      if (v > seen && may_log_counters) {
        logged_counter = true;
        spdlog::warn("t={:.1f}s {}: {} more {} ({} in all){}", t, d.name, v - seen, what, v,
                     std::string_view(what) == "errors" && !h.lastError().empty() ? ": " + h.lastError() : "");
        seen = v;
      }
    };
    grew(h.errors, r.errors, "errors");
    grew(h.drops, r.drops, "samples lost by the device");
    grew(h.overflows, r.overflows, "samples lost to a full queue");
    grew(h.reconnects, r.reconnects, "reconnects");
    if (logged_counter) r.counters_logged = now;
  }
  const auto snapshot = p.snapshots.read();
  const FusionSnapshot& s = *snapshot;
  static constexpr const char* kFilterInputs[] = {"IMU attitude", "wheel", "compass", "SLAM pose"};
  for (std::size_t k = 0; k < s.ekf_gated.size(); ++k) {
    if (s.ekf_gated[k] > p.ekf_gated_seen[k]) {
      spdlog::warn("t={:.1f}s fusion: {} {} measurement(s) rejected by the filter's gate ({} in all)", t,
                   s.ekf_gated[k] - p.ekf_gated_seen[k], kFilterInputs[k], s.ekf_gated[k]);
      p.ekf_gated_seen[k] = s.ekf_gated[k];
    }
  }
  if (s.late_samples > p.late_seen) p.late_seen = s.late_samples;
  for (std::size_t i = 0; i < s.suspect.size(); ++i) {
    const auto name = state::toString(static_cast<state::MotionInput>(i));
    if (s.suspect[i] && !p.suspect_seen[i]) {
      spdlog::warn("t={:.1f}s fusion: {} is suspect: {}; the filter goes on without it", t, name,
                   s.suspect_reason[i].data());
      p.suspect_incidents.push_back(fmt::format("{} suspect from {:.1f} s ({})", name, t, s.suspect_reason[i].data()));
    } else if (!s.suspect[i] && p.suspect_seen[i]) {
      spdlog::info("t={:.1f}s fusion: {} agrees with the others again and is used again", t, name);
    }
    p.suspect_seen[i] = s.suspect[i];
  }
  if (s.filter_reanchors > p.reanchors_seen) {
    spdlog::warn(
        "t={:.1f}s fusion: the filter rejected a run of good scan matches and was put back on them ({} in all)", t,
        s.filter_reanchors);
    p.reanchors_seen = s.filter_reanchors;
  }
  if (s.localization != p.localization_seen) {
    if (p.localization_seen != FusionSnapshot::Localization::kOff ||
        s.localization != FusionSnapshot::Localization::kInitializing) {
      spdlog::info("t={:.1f}s slam: {} -> {}{}", t, localizationName(p.localization_seen),
                   localizationName(s.localization),
                   s.localization == FusionSnapshot::Localization::kDeadReckoning
                       ? fmt::format(" (no scan for {:.1f} s)", s.scan_age_s)
                       : "");
    }
    p.localization_seen = s.localization;
  }
}

std::string Daemon::missionSummary() const {
  const Parts& p = *parts_;
  std::vector<std::string> problems;
  {
    std::lock_guard lock(p.records_mutex);
    for (std::size_t i = 0; i < p.records.size() && i < p.devices.size(); ++i) {
      const auto& r = p.records[i];
      std::vector<std::string> what = r.incidents;
      if (r.state == hal::DeviceState::kStalled) what.push_back("stalled at the end");
      const hal::DeviceHealth& h = *p.devices[i].health;
      const auto counted = [&](const std::atomic<std::uint64_t>& c, const char* what_text) {
        if (const std::uint64_t v = c.load(std::memory_order_relaxed); v > 0) {
          what.push_back(fmt::format("{} {}", v, what_text));
        }
      };
      counted(h.errors, "errors");
      counted(h.drops, "samples lost");
      counted(h.overflows, "queue overflows");
      counted(h.reconnects, "reconnects");
      if (!what.empty()) problems.push_back(fmt::format("{}: {}", p.devices[i].name, fmt::join(what, ", ")));
    }
  }
  const auto snapshot = p.snapshots.read();
  const FusionSnapshot& s = *snapshot;
  std::uint64_t rejected = 0;
  for (auto g : s.ekf_gated) rejected += g;
  if (rejected > 0) {
    problems.push_back(fmt::format("filter rejected {} IMU, {} wheel, {} compass, {} SLAM measurements", s.ekf_gated[0],
                                   s.ekf_gated[1], s.ekf_gated[2], s.ekf_gated[3]));
  }
  if (s.late_samples > 0) problems.push_back(fmt::format("{} samples fused late", s.late_samples));
  {
    std::lock_guard lock(p.records_mutex);
    for (const auto& incident : p.suspect_incidents) problems.push_back("fusion: " + incident);
  }
  if (s.filter_reanchors > 0) {
    problems.push_back(fmt::format("filter re-anchored on the scans {} times", s.filter_reanchors));
  }
  {
    std::lock_guard lock(p.note_mutex);
    if (p.failed_saves > 0) problems.push_back(fmt::format("{} of {} saves failed", p.failed_saves, p.saves));
  }
  const std::string line = statusLine();
  if (problems.empty()) return line + "; nothing went wrong during the mission";
  return fmt::format("{}; during the mission: {}", line, fmt::join(problems, "; "));
}

std::optional<slam::LogOddsGrid> Daemon::currentMap(std::string& missing) {
  Parts& p = *parts_;
  // The map belongs to the thread that builds it: with loop closure, every
  // node's scan at its optimised pose (over the map of the mission before a
  // restart), built while the loop-closure thread waits; otherwise the
  // front end's map, copied while fusion waits.
  constexpr auto kPauseTimeout = std::chrono::seconds(2);
  std::optional<slam::LogOddsGrid> map;
  if (p.loop_closure && p.loop_closure->report().graph.nodes > 0) {
    slam::LogOddsGridOptions grid;
    grid.resolution_m = p.config.slam.resolution_m;
    map = p.loop_closure->buildMapNow(grid, p.config.laserInRobot(), kPauseTimeout);
    if (!map) missing = "the loop-closure thread did not pause for the map within 2 s";
  } else if (p.config.slam.enabled && p.fusion) {
    map = p.fusion->copyMap(kPauseTimeout);
    if (!map) missing = "the fusion thread did not pause for the map within 2 s";
  }
  return map;
}

void Daemon::saveMapStateIfDue() {
  Parts& p = *parts_;
  if (!p.journal || p.config.world_model.map_state_period_s <= 0.0) return;
  const double now = toSeconds(p.clock->now());
  if (now < p.next_map_state_s) return;
  const std::optional<Pose2D> pose = p.mapStatePose();
  if (!pose) return;
  std::lock_guard lock(p.save_mutex);
  std::string missing;
  const auto map = currentMap(missing);
  if (!map || map->empty()) return;  // tried again on the next loop
  p.next_map_state_s = now + p.config.world_model.map_state_period_s;
  if (auto ok = writeMapState(p.state_dir, *map, *pose, now); !ok) {
    spdlog::error("map state not written: {} (the previous one stays)", ok.error().message);
  }
}

Daemon::SaveReport Daemon::saveOutputs(std::string_view why) {
  Parts& p = *parts_;
  std::lock_guard lock(p.save_mutex);
  SaveReport report;
  const auto wall_start = std::chrono::steady_clock::now();
  // The run's folder may have vanished (a pulled disk, an operator's rm):
  // make it again; everything is still in memory.
  if (auto made = ensureDirectory(p.output_dir); !made) {
    report.failed.push_back(made.error().message);
  } else {
    auto put = [&](const std::string& name, const std::string& text) {
      const std::string path = (std::filesystem::path(p.output_dir) / name).string();
      if (auto ok = writeFileAtomically(path, text); ok) {
        report.written.push_back(path);
      } else {
        report.failed.push_back(ok.error().message);
      }
    };
    // Small files first; each file is written on its own, so that one that
    // does not fit does not keep the others from being tried.
    const nlohmann::json status = statusJson();
    put("status.json", status.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    put("victims.json", victimsJson().dump(2) + "\n");
    if (p.detection_log) {
      // Appended as the mission goes; a save waits until it holds every
      // hypothesis fused so far.
      const std::string path = (std::filesystem::path(p.output_dir) / "detections.jsonl").string();
      if (p.detection_log->flush(std::chrono::seconds(2))) {
        report.written.push_back(path);
      } else {
        report.failed.push_back(path + ": the writer did not catch up within 2 s");
      }
    }
    put("hazmats.json", hazmatsJson().dump(2) + "\n");
    std::ostringstream csv;
    // The pose and its covariance over (x, y, yaw), upper triangle by rows.
    csv << "time_s,x_m,y_m,yaw_rad,var_x,cov_xy,cov_x_yaw,var_y,cov_y_yaw,var_yaw\n";
    const std::size_t n = p.trajectory.size();
    std::vector<Pose2D> path;
    path.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& pt = p.trajectory[i];
      const Eigen::Matrix3d& c = pt.covariance;
      csv << fmt::format("{:.6f},{:.6f},{:.6f},{:.6f},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", toSeconds(pt.time),
                         pt.pose.x, pt.pose.y, pt.pose.yaw, c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2));
      path.push_back(pt.pose);
    }
    put("trajectory.csv", csv.str());
    if (p.sim_world) {
      // The truth up to now (the whole mission once it is over).
      const Duration until = std::min(p.truth_horizon, p.clock->now().time_since_epoch());
      const hal::RobotDescription& robot = p.sim_world->description();
      const hal::sim::TruthCameras cameras{
          hal::sim::CameraIntrinsics::fromModel(robot.visual_camera.model, p.config.visual_camera.width,
                                                p.config.visual_camera.height),
          hal::sim::CameraIntrinsics::fromModel(robot.thermal_camera.model, p.config.thermal_camera.width,
                                                p.config.thermal_camera.height)};
      put("truth.json", hal::sim::truthDocument(*p.sim_world, cameras, until).dump(1) + "\n");
    }
    std::string map_missing;
    const std::optional<slam::LogOddsGrid> map = currentMap(map_missing);
    const std::optional<Pose2D> pose_now = p.mapStatePose();
    if (map && !map->empty() && p.journal && pose_now) {
      // The state a restart of this mission maps on from.
      if (auto ok = writeMapState(p.state_dir, *map, *pose_now, toSeconds(p.clock->now())); !ok) {
        report.failed.push_back(ok.error().message);
      }
    }
    // The objects as one snapshot has them: map.png, map.tif and pois.csv
    // number them alike.
    std::vector<MapObject> objects;
    std::vector<Poi> pois;
    {
      const auto snapshot = p.snapshots.read();
      for (const auto* list : {&snapshot->victims, &snapshot->hazmats}) {
        for (const ObjectSummary& o : *list) {
          objects.push_back({o.id, o.object_class, o.state, o.x_m, o.y_m, o.covariance[0], o.covariance[1],
                             o.covariance[3], o.confidence, std::string(o.label.data())});
          // The report holds what the robot stands by: active and confirmed objects.
          if (o.state != worldmodel::ObjectState::kActive && o.state != worldmodel::ObjectState::kConfirmed) continue;
          const bool victim = o.object_class == worldmodel::ObjectClass::kVictim;
          const auto seen = p.started_system + std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                                   std::chrono::duration<double>(o.first_seen_s - p.started_clock_s));
          pois.push_back({o.id, seen, victim ? fmt::format("victim{}", o.id) : std::string(o.label.data()), o.x_m,
                          o.y_m, o.z_m, p.config.outputs.robot_name, 'A', victim ? "victim" : "hazmat"});
        }
      }
    }
    put("pois.csv",
        poisCsv({p.config.outputs.team, p.config.outputs.country, p.run_id, std::chrono::system_clock::now()}, pois));
    const std::string stem = (std::filesystem::path(p.output_dir) / "map").string();
    if (!map_missing.empty()) {
      report.failed.push_back(fmt::format("{}.*: not written: {}", stem, map_missing));
    } else if (map && !map->empty()) {
      if (auto ok = writeMapServerPair(*map, stem); ok) {
        report.written.push_back(stem + ".pgm");
        report.written.push_back(stem + ".yaml");
      } else {
        report.failed.push_back(ok.error().message + " (map.yaml is written only with its map.pgm)");
      }
      if (auto ok = writeMapPng(*map, path, objects, stem + ".png"); ok) {
        report.written.push_back(stem + ".png");
      } else {
        report.failed.push_back(ok.error().message);
      }
      std::optional<GeoAnchor> anchor;
      if (p.config.outputs.has_anchor) {
        anchor = GeoAnchor{p.config.outputs.anchor_latitude_deg, p.config.outputs.anchor_longitude_deg,
                           p.config.outputs.anchor_heading_deg};
      }
      if (auto ok = writeGeoTiff(*map, path, objects, stem + ".tif", anchor); ok) {
        report.written.push_back(stem + ".tif");
      } else {
        report.failed.push_back(ok.error().message);
      }
    }
  }
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  std::lock_guard note(p.note_mutex);
  ++p.saves;
  p.last_failed_files = report.failed;
  if (!report.ok()) {
    ++p.failed_saves;
    p.last_save_error = fmt::format("{} of {} files not written: {}", report.failed.size(),
                                    report.failed.size() + report.written.size(), fmt::join(report.failed, "; "));
    for (const auto& f : report.failed) spdlog::error("save ({}): {}", why, f);
    spdlog::error("save ({}): {} files written, {} failed; everything stays in memory for the next save", why,
                  report.written.size(), report.failed.size());
    return report;
  }
  p.last_save_error.clear();
  p.last_save_time = fmt::format("{:.3f}", toSeconds(p.clock->now()));
  p.last_save_utc = isoUtc(std::chrono::system_clock::now());
  spdlog::info("save ({}): {} files in {} ({:.2f} s)", why, report.written.size(), p.output_dir, took_s);
  return report;
}

std::string Daemon::verdictReply(const StatusRequest& request) {
  const Parts& p = *parts_;
  const bool confirm = request.cmd == "confirm";
  const auto error = [&](const char* code, std::string message) {
    return errorReply({code, std::move(message), request.id});
  };
  const nlohmann::json id_arg = request.args.contains("id") ? request.args["id"] : nlohmann::json();
  if (!id_arg.is_number_integer() || id_arg.get<std::int64_t>() < 1 ||
      id_arg.get<std::int64_t>() > std::numeric_limits<std::uint32_t>::max()) {
    return error("bad_request",
                 fmt::format("'{}' needs the object's id, a positive integer: {{\"cmd\": \"{}\", \"id\": 3}}",
                             request.cmd, request.cmd));
  }
  const auto id = static_cast<std::uint32_t>(id_arg.get<std::int64_t>());
  if (!p.config.world_model.enabled || !p.fusion) {
    return error("world_model_disabled", "the world model is off in this daemon's configuration (world_model.enabled)");
  }
  // The answer comes from the fusion thread, which alone changes objects;
  // the snapshot only names the object in the messages.
  const auto outcome = p.fusion->requestVerdict(
      id, confirm ? worldmodel::ObjectState::kConfirmed : worldmodel::ObjectState::kDiscarded, std::chrono::seconds(2));
  if (!outcome.reply) {
    if (outcome.failure == OperatorRequests::Failure::kBusy) {
      return error("busy", "too many verdicts wait for the fusion thread; nothing was changed, try again");
    }
    return error("timed_out",
                 fmt::format("the fusion thread did not answer within 2 s; the {} of object {} may still be applied "
                             "(check with 'victims' or 'hazmats')",
                             confirm ? "confirmation" : "discarding", id));
  }
  const VerdictReply& r = *outcome.reply;
  using Result = worldmodel::WorldModel::VerdictResult;
  switch (r.result) {
    case Result::kApplied:
      spdlog::info("object {} {} by {}", id, confirm ? "confirmed" : "discarded", request.client.describe());
      return okReply(request.id, {{"id", id}, {"state", worldmodel::objectStateName(r.state)}, {"time_s", r.time_s}});
    case Result::kFrozen:
      return error("object_frozen", fmt::format("object {} is already {}: an operator's verdict is final", id,
                                                worldmodel::objectStateName(r.state)));
    case Result::kUnknownId:
    case Result::kNotAVerdict: break;
  }
  return error("unknown_object", fmt::format("there is no object {} (usarctl victims, usarctl hazmats list them)", id));
}

std::string Daemon::handle(const StatusRequest& request) {
  const std::string& cmd = request.cmd;
  if (cmd == "status") return okReply(request.id, statusJson());
  if (cmd == "pose") return okReply(request.id, poseJson());
  if (cmd == "victims") return okReply(request.id, victimsJson());
  if (cmd == "hazmats") return okReply(request.id, hazmatsJson());
  if (cmd == "save") {
    spdlog::info("save requested by {}", request.client.describe());
    const SaveReport saved = saveOutputs("request");
    if (!saved.ok()) {
      return errorReply({"save_failed",
                         fmt::format("{} of {} files not written: {}", saved.failed.size(),
                                     saved.failed.size() + saved.written.size(), fmt::join(saved.failed, "; ")),
                         request.id});
    }
    return okReply(request.id, {{"files", saved.written}});
  }
  if (cmd == "confirm" || cmd == "discard") return verdictReply(request);
  if (cmd == "shutdown") {
    spdlog::warn("shutdown requested by {}", request.client.describe());
    requestShutdown();
    return okReply(request.id, {{"shutting_down", true}});
  }
  return errorReply({"unknown_command",
                     "unknown command '" + cmd +
                         "'; this daemon answers: status, pose, victims, hazmats, confirm, discard, save, shutdown",
                     request.id});
}

}  // namespace usard::daemon
