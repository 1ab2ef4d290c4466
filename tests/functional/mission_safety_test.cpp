// No operator action loses the mission: signals save, `save` writes the map,
// autosave and the mission's end write everything, each run keeps its own
// folder, a write error loses only the files that do not fit, and the status
// socket stays usable for the operator.

#include <gtest/gtest.h>

#include <poll.h>
#include <pwd.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "daemon_process.hpp"
#include "usard/testing/files.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

/// config/sim-room.yaml with its scenario made absolute and `insertions`
/// (section header -> lines to add under it) applied; written into `dir`.
std::string roomConfig(const TempDir& dir, const std::vector<std::pair<std::string, std::string>>& insertions,
                       const std::string& name = "sim.yaml") {
  std::string config = shippedConfigText("config/sim-room.yaml");
  const std::string relative = "scenario: scenarios/room.yaml";
  config.replace(config.find(relative), relative.size(), "scenario: " USARD_SOURCE_DIR "/config/scenarios/room.yaml");
  for (const auto& [header, lines] : insertions) {
    const auto at = config.find("\n" + header + "\n");
    if (at == std::string::npos) {
      ADD_FAILURE() << "no section " << header << " in sim-room.yaml";
      continue;
    }
    config.insert(at + header.size() + 2, lines);
  }
  const std::string path = dir.path() + "/" + name;
  std::ofstream(path) << config;
  return path;
}

/// Polls `done` every 50 ms until it holds or `timeout` passes.
template <typename Pred>
bool waitUntil(Pred done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return done();
}

std::uint64_t mapUpdates(const DaemonProcess& d) {
  const auto r = d.request({{"cmd", "status"}});
  if (!r || !(*r)["ok"].get<bool>()) return 0;
  return (*r)["result"]["map"]["updates"].get<std::uint64_t>();
}

const std::vector<std::string> kEveryOutput{"run.json", "status.json",    "victims.json", "hazmats.json",
                                            "pois.csv", "trajectory.csv", "truth.json",   "map.pgm",
                                            "map.yaml", "map.png",        "map.tif",      "detections.jsonl"};

void expectEveryOutput(const std::string& dir) {
  for (const auto& f : kEveryOutput) {
    EXPECT_TRUE(fs::exists(dir + "/" + f)) << dir << "/" << f;
    if (fs::exists(dir + "/" + f)) {
      // detections.jsonl is empty while nothing was detected.
      if (f != "detections.jsonl") {
        EXPECT_GT(fs::file_size(dir + "/" + f), 0U) << f;
      }
      // Outputs are 0640 like their folder's umask promises, map.tif included.
      struct stat st {};
      ASSERT_EQ(::stat((dir + "/" + f).c_str(), &st), 0);
      EXPECT_EQ(st.st_mode & 0777, 0640U) << f;
    }
  }
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_NE(e.path().filename().string().rfind('.', 0), 0U) << "a temporary file is left: " << e.path();
  }
}

TEST(MissionSafety, SighupAndSigusr1SaveEverythingAndTheDaemonGoesOn) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  ASSERT_TRUE(waitUntil([&] { return mapUpdates(d) > 0; }, 20s)) << "no map after 20 s";
  const std::string run = fs::canonical(d.outputs()).string();
  for (int sig : {SIGHUP, SIGUSR1}) {
    for (const auto& f : kEveryOutput) fs::remove(run + "/" + f);
    d.sendSignal(sig);
    EXPECT_TRUE(waitUntil([&] { return fs::exists(run + "/map.tif") && fs::exists(run + "/trajectory.csv"); }, 10s))
        << strsignal(sig) << " did not save\n"
        << d.stderrText();
    std::this_thread::sleep_for(300ms);
    EXPECT_TRUE(d.running()) << strsignal(sig) << " must not stop the daemon";
    EXPECT_TRUE(d.request({{"cmd", "status"}}).has_value());
    for (const auto& f : kEveryOutput) {
      if (f != "run.json") {
        EXPECT_TRUE(fs::exists(run + "/" + f)) << strsignal(sig) << ": " << f;
      }
    }
  }
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);
  EXPECT_TRUE(fs::exists(d.socketPath()) == false) << "the socket file is removed";
}

TEST(MissionSafety, SaveWritesTheMapWhileTheMissionRuns) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  ASSERT_TRUE(waitUntil([&] { return mapUpdates(d) > 0; }, 20s));
  const CommandResult save = d.usarctl({"save"});
  ASSERT_EQ(save.exit_code, 0) << save.out << save.err;
  for (const char* f : {"map.pgm", "map.yaml", "map.png", "map.tif"}) {
    EXPECT_NE(save.out.find(f), std::string::npos) << f << " not in the save's list:\n" << save.out;
  }
  expectEveryOutput(fs::canonical(d.outputs()).string());
  EXPECT_TRUE(d.running());
  // The daemon goes on fusing after the save parked its threads.
  const auto before = d.request({{"cmd", "status"}});
  std::this_thread::sleep_for(1s);
  const auto after = d.request({{"cmd", "status"}});
  ASSERT_TRUE(before && after);
  EXPECT_GT((*after)["result"]["fusion"]["laser_scans"].get<std::uint64_t>(),
            (*before)["result"]["fusion"]["laser_scans"].get<std::uint64_t>());
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);
}

TEST(MissionSafety, TwoRunsKeepTwoFoldersAndLatestNamesTheNewest) {
  TempDir root, scratch;
  const std::string config = configForThisBuild(USARD_SOURCE_DIR "/config/sim-room.yaml", scratch.path());
  const auto runOnce = [&] {
    return runCommand({USARD_BIN, "--config", config, "--outputs", root.path(), "--speed", "0", "--duration", "2"},
                      kSanitizedBuild ? 120s : 60s);
  };
  const CommandResult first = runOnce();
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const std::string first_run = fs::canonical(root.path() + "/latest").string();
  const std::string first_trajectory = readWholeFile(first_run + "/trajectory.csv");
  ASSERT_FALSE(first_trajectory.empty());
  const CommandResult second = runOnce();
  ASSERT_EQ(second.exit_code, 0) << second.err;
  std::set<std::string> runs;
  for (const auto& e : fs::directory_iterator(root.path() + "/runs")) runs.insert(e.path().string());
  ASSERT_EQ(runs.size(), 2U);
  const std::string second_run = fs::canonical(root.path() + "/latest").string();
  EXPECT_NE(first_run, second_run);
  EXPECT_TRUE(runs.count(first_run) == 1 && runs.count(second_run) == 1);
  EXPECT_EQ(readWholeFile(first_run + "/trajectory.csv"), first_trajectory) << "the second run overwrote the first";
  for (const auto& run : runs) {
    expectEveryOutput(run);
    const auto info = nlohmann::json::parse(readWholeFile(run + "/run.json"));
    EXPECT_EQ(fs::path(run).filename().string(), info.at("run_id").get<std::string>());
    EXPECT_EQ(info.at("started_utc").get<std::string>().size(), 24U) << "ISO 8601 with milliseconds and Z";
    const auto status = nlohmann::json::parse(readWholeFile(run + "/status.json"));
    EXPECT_EQ(status.at("run").at("id"), info.at("run_id"));
  }
}

TEST(MissionSafety, AFailedStartLeavesNoFolderAndLatestAsItWas) {
  DaemonProcess first({});
  ASSERT_TRUE(first.waitForSocket(10s));
  const std::string latest_before = fs::canonical(first.outputs()).string();
  // A second daemon on the same socket is refused (69): it must leave
  // neither a run folder nor a new root behind.
  TempDir scratch;
  const std::string fresh_root = scratch.path() + "/never-made";
  for (const std::string& root : {first.outputsRoot(), fresh_root}) {
    const CommandResult second = runCommand(
        {USARD_BIN, "--config", USARD_SOURCE_DIR "/config/sim.yaml", "--outputs", root, "--socket", first.socketPath()},
        10s);
    EXPECT_EQ(second.exit_code, 69) << second.err;
  }
  EXPECT_FALSE(fs::exists(fresh_root)) << "a failed start left its output folder";
  std::size_t runs = 0;
  for (const auto& e : fs::directory_iterator(first.outputsRoot() + "/runs")) runs += e.is_directory() ? 1 : 0;
  EXPECT_EQ(runs, 1U);
  EXPECT_EQ(fs::canonical(first.outputs()).string(), latest_before);
}

TEST(MissionSafety, AWriteErrorStillWritesEveryFileThatFits) {
  // A file-size limit fails every write past it with EFBIG, as a full disk
  // fails them with ENOSPC: the small files must still be written.
  TempDir root, scratch;
  const CommandResult run = runCommand({"/usr/bin/prlimit", "--fsize=12000", "--", USARD_BIN, "--config",
                                        configForThisBuild(USARD_SOURCE_DIR "/config/sim-room.yaml", scratch.path()),
                                        "--outputs", root.path(), "--speed", "0", "--duration", "3"},
                                       kSanitizedBuild ? 120s : 60s);
  EXPECT_EQ(run.exit_code, 74) << "outputs not all written is EX_IOERR\n" << run.err;
  const std::string dir = fs::canonical(root.path() + "/latest").string();
  // Sizes in this run: status.json about 9 kB, trajectory.csv 3 kB, map.tif
  // 6 kB, pois.csv 0.1 kB; truth.json 22 kB, the operator's map.png 23 kB,
  // map.pgm 100 kB and the state folder's map-state.bin do not fit. map.tif
  // comes after map.pgm and map.png: a failure stops nothing.
  for (const char* fits : {"run.json", "status.json", "victims.json", "hazmats.json", "pois.csv", "trajectory.csv",
                           "map.tif", "detections.jsonl"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + fits)) << fits << " fits and must be written\n" << run.err;
  }
  for (const char* too_large : {"truth.json", "map.pgm", "map.png"}) {
    EXPECT_FALSE(fs::exists(dir + "/" + too_large)) << too_large;
    EXPECT_NE(run.err.find(std::string(too_large) + ".tmp': File too large"), std::string::npos) << run.err;
  }
  EXPECT_FALSE(fs::exists(dir + "/map.yaml")) << "map.yaml names map.pgm: it goes only with it";
  EXPECT_NE(run.err.find("map-state.bin.tmp': File too large"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("4 failed; everything stays in memory"), std::string::npos) << run.err;
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_NE(e.path().filename().string().rfind('.', 0), 0U) << "a temporary file is left: " << e.path();
  }
}

TEST(MissionSafety, AutosaveAndKeepRunningWriteEverythingWithoutBeingAsked) {
  TempDir dir;
  std::string config = roomConfig(dir, {{"outputs:", "  autosave_period_s: 1\n"}});
  DaemonProcess::Options options = DaemonProcess::Options::withArgs({"--duration", "0"});
  options.config = config;
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  EXPECT_TRUE(waitUntil([&] { return fs::exists(d.outputs() + "/map.tif"); }, 15s)) << d.stderrText();
  const auto status = d.request({{"cmd", "status"}});
  ASSERT_TRUE(status);
  EXPECT_GE((*status)["result"]["persistence"]["saves"].get<int>(), 1);
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);

  // keep-running: the outputs at the mission's end, while status is served.
  TempDir dir2;
  std::string keep = readWholeFile(roomConfig(dir2, {}));
  const std::string at_end = "at_mission_end: exit";
  keep.replace(keep.find(at_end), at_end.size(), "at_mission_end: keep-running");
  std::ofstream(dir2.path() + "/keep.yaml") << keep;
  DaemonProcess::Options keep_options = DaemonProcess::Options::withArgs({"--duration", "2", "--speed", "0"});
  keep_options.config = dir2.path() + "/keep.yaml";
  DaemonProcess k(keep_options);
  ASSERT_TRUE(k.waitForSocket(10s)) << k.stderrText();
  ASSERT_TRUE(waitUntil(
      [&] {
        const auto r = k.request({{"cmd", "status"}});
        return r && (*r)["result"]["mission_complete"].get<bool>();
      },
      kSanitizedBuild ? 120s : 30s));
  EXPECT_TRUE(waitUntil([&] { return fs::exists(k.outputs() + "/map.tif"); }, 10s)) << k.stderrText();
  expectEveryOutput(fs::canonical(k.outputs()).string());
  EXPECT_TRUE(k.running());
  k.sendSignal(SIGTERM);
  EXPECT_EQ(k.waitExit(10s), 0);
}

TEST(MissionSafety, CheckConfigAppliesTheCommandLine) {
  const CommandResult bad =
      runCommand({USARD_BIN, "--speed", "-1", "--check-config", USARD_SOURCE_DIR "/config/sim.yaml"}, 10s);
  EXPECT_EQ(bad.exit_code, 78) << bad.out << bad.err;
  EXPECT_NE(bad.err.find("--speed"), std::string::npos) << bad.err;
  const CommandResult good = runCommand({USARD_BIN, "--check-config", USARD_SOURCE_DIR "/config/sim.yaml"}, 10s);
  EXPECT_EQ(good.exit_code, 0) << good.err;
  const CommandResult help = runCommand({USARD_BIN, "--help"}, 10s);
  for (const char* code : {"64", "69", "70", "74", "78", "SIGHUP", "SIGUSR1"}) {
    EXPECT_NE(help.out.find(code), std::string::npos) << code << " missing from --help";
  }
}

/// A raw connection for the socket tests below.
class Connection {
 public:
  explicit Connection(const std::string& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~Connection() { ::close(fd_); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  bool connected() const { return connected_; }
  bool send(const std::string& s) const { return ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == ssize_t(s.size()); }
  /// Everything until the server closes or `timeout` passes; `closed` says which.
  std::string readUntilClosed(std::chrono::milliseconds timeout, bool* closed) const {
    std::string got;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    *closed = false;
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) {
        *closed = true;
        break;
      }
      got.append(buf, static_cast<std::size_t>(n));
    }
    return got;
  }

 private:
  int fd_{-1};
  bool connected_{false};
};

TEST(MissionSafety, IdleAndHalfSentClientsAreDisconnectedAndTheLogSaysSo) {
  TempDir dir;
  DaemonProcess::Options options = DaemonProcess::Options::withArgs({"--duration", "0"});
  options.config = roomConfig(dir, {{"status:", "  idle_timeout_s: 1.5\n  partial_line_timeout_s: 0.5\n"}});
  DaemonProcess d(options);
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  Connection half(d.socketPath()), idle(d.socketPath()), busy(d.socketPath());
  ASSERT_TRUE(half.connected() && idle.connected() && busy.connected());
  ASSERT_TRUE(half.send("{\"cmd\":\"sta"));
  bool closed = false;
  const std::string half_reply = half.readUntilClosed(3s, &closed);
  EXPECT_TRUE(closed) << "a half-sent line must not hold its slot";
  EXPECT_NE(half_reply.find("partial_line_timeout"), std::string::npos) << half_reply;
  // A client that keeps asking stays; one that says nothing goes.
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(busy.send("{\"cmd\":\"pose\"}\n"));
    std::this_thread::sleep_for(300ms);
  }
  const std::string idle_reply = idle.readUntilClosed(2s, &closed);
  EXPECT_TRUE(closed);
  EXPECT_NE(idle_reply.find("idle_timeout"), std::string::npos) << idle_reply;
  EXPECT_TRUE(busy.send("{\"cmd\":\"pose\"}\n")) << "the busy client is still connected";
  const auto status = d.request({{"cmd", "status"}});
  ASSERT_TRUE(status);
  EXPECT_GE((*status)["result"]["status_server"]["timed_out_connections"].get<int>(), 2);
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);
  const std::string log = d.stderrText();
  EXPECT_NE(log.find("sent part of a line"), std::string::npos) << log;
  EXPECT_NE(log.find("idle for"), std::string::npos) << log;
}

TEST(MissionSafety, SixtyFourIdleClientsDoNotLockTheOperatorOut) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::vector<std::unique_ptr<Connection>> idle;
  for (int i = 0; i < 64; ++i) {
    idle.push_back(std::make_unique<Connection>(d.socketPath()));
    ASSERT_TRUE(idle.back()->connected());
  }
  std::this_thread::sleep_for(300ms);  // all accepted: every slot is taken
  // usarctl as root (or as the daemon's own user) always gets in: it
  // replaces the client idle longest.
  const CommandResult status = d.usarctl({"status"});
  EXPECT_EQ(status.exit_code, 0) << status.out << status.err;
  EXPECT_NE(status.out.find("usard"), std::string::npos);
  const CommandResult save = d.usarctl({"--json", "status"});
  ASSERT_EQ(save.exit_code, 0);
  const auto reply = nlohmann::json::parse(save.out);
  EXPECT_GE(reply["result"]["status_server"]["evicted_connections"].get<int>(), 1);
  bool closed = false;
  const std::string evicted = idle.front()->readUntilClosed(1s, &closed);
  EXPECT_TRUE(closed) << "the first, idlest client made room";
  EXPECT_NE(evicted.find("evicted"), std::string::npos) << evicted;

  // Someone else, with every ordinary slot taken, is turned away, and the
  // log says so. Only root can act as another user here.
  if (::geteuid() != 0) GTEST_SKIP() << "turning an ordinary user away needs root to become one";
  ::chmod(d.socketPath().c_str(), 0666);
  const pid_t child = ::fork();
  if (child == 0) {
    const passwd* nobody = ::getpwnam("nobody");
    if (nobody == nullptr || ::setgid(nobody->pw_gid) != 0 || ::setuid(nobody->pw_uid) != 0) ::_exit(3);
    Connection c(d.socketPath());
    bool gone = false;
    const std::string r = c.readUntilClosed(2s, &gone);
    ::_exit(c.connected() && gone && r.find("too_many_clients") != std::string::npos ? 0 : 1);
  }
  int wstatus = 0;
  ASSERT_EQ(::waitpid(child, &wstatus, 0), child);
  EXPECT_TRUE(WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0) << "exit " << WEXITSTATUS(wstatus);
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);
  const std::string log = d.stderrText();
  EXPECT_NE(log.find("replaces client"), std::string::npos) << log;
  EXPECT_NE(log.find("refused 1 connection"), std::string::npos) << log;
}

TEST(MissionSafety, EveryThreadIsNamedForPsTopPerfAndGdb) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  std::this_thread::sleep_for(500ms);
  std::multiset<std::string> names;
  for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(d.pid()) + "/task")) {
    std::string comm = readWholeFile(task.path().string() + "/comm");
    if (!comm.empty() && comm.back() == '\n') comm.pop_back();
    names.insert(comm);
  }
  // The kernel keeps 15 characters: usard-wheel_encoders is usard-wheel_enc.
  for (const char* expected : {"usard-fusion", "usard-laser", "usard-imu", "usard-wheel_enc", "usard-visual_ca",
                               "usard-thermal_c", "usard-detect", "usard-status", "usard-loopclose"}) {
    EXPECT_GE(names.count(expected), 1U) << expected;  // library pools inherit their creator's name
  }
  EXPECT_EQ(names.count("usard"), 1U) << "only the main thread keeps the process name";
  d.sendSignal(SIGTERM);
  EXPECT_EQ(d.waitExit(10s), 0);
}

TEST(MissionSafety, ADuplicateKeyRequestIsRefusedAndNamesWhoAskedForAShutdown) {
  DaemonProcess d(DaemonProcess::Options::withArgs({"--duration", "0"}));
  ASSERT_TRUE(d.waitForSocket(10s)) << d.stderrText();
  Connection c(d.socketPath());
  ASSERT_TRUE(c.send("{\"cmd\":\"status\",\"cmd\":\"shutdown\"}\n"));
  bool closed = false;
  const std::string reply = c.readUntilClosed(1s, &closed);
  EXPECT_NE(reply.find("duplicate key"), std::string::npos) << reply;
  EXPECT_NE(reply.find("\"ok\":false"), std::string::npos) << reply;
  std::this_thread::sleep_for(300ms);
  EXPECT_TRUE(d.running()) << "a duplicate \"cmd\" must not shut the daemon down";
  const CommandResult stop = d.usarctl({"shutdown"});
  EXPECT_EQ(stop.exit_code, 0) << stop.err;
  EXPECT_EQ(d.waitExit(10s), 0);
  const std::string log = d.stderrText();
  EXPECT_NE(log.find("shutdown requested by client"), std::string::npos) << log;
  EXPECT_NE(log.find("usarctl"), std::string::npos) << log;
}

}  // namespace
}  // namespace usard::testing
