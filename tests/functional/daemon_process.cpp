#include "daemon_process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "usard/testing/files.hpp"
#include "usard/usarctl/client.hpp"

namespace usard::testing {
namespace {

std::atomic<int> g_counter{0};

/// fork + exec with stdout/stderr redirected to files.
pid_t spawn(const std::vector<std::string>& argv, const std::map<std::string, std::string>& env,
            const std::string& out_file, const std::string& err_file) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int out = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int in = ::open("/dev/null", O_RDONLY);
    if (out < 0 || err < 0 || in < 0) ::_exit(127);
    ::dup2(in, 0);
    ::dup2(out, 1);
    ::dup2(err, 2);
    for (const auto& [k, v] : env) ::setenv(k.c_str(), v.c_str(), 1);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  return pid;
}

std::optional<int> waitPid(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    int status = 0;
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) {
      if (WIFEXITED(status)) return WEXITSTATUS(status);
      if (WIFSIGNALED(status)) return -WTERMSIG(status);
      return -1;
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace

TempDir::TempDir() {
  path_ = "/tmp/usard-test-" + std::to_string(::getpid()) + "-" + std::to_string(g_counter++);
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

CommandResult runCommand(const std::vector<std::string>& argv, std::chrono::milliseconds timeout,
                         const std::map<std::string, std::string>& env) {
  TempDir dir;
  const std::string out = dir.path() + "/out", err = dir.path() + "/err";
  const pid_t pid = spawn(argv, env, out, err);
  CommandResult r;
  auto status = waitPid(pid, timeout);
  if (!status) {
    ::kill(pid, SIGKILL);
    waitPid(pid, std::chrono::seconds(5));
  } else {
    r.exit_code = *status;
  }
  r.out = readWholeFile(out);
  r.err = readWholeFile(err);
  return r;
}

namespace {
/// The end of the block that starts at `begin`: the next line indented by
/// `indent` spaces or fewer.
std::size_t blockEnd(const std::string& text, std::size_t begin, std::size_t indent) {
  for (std::size_t line = text.find('\n', begin); line != std::string::npos; line = text.find('\n', line + 1)) {
    const auto first = text.find_first_not_of(' ', line + 1);
    if (first == std::string::npos) return text.size();
    if (text[first] == '\n' || text[first] == '#') continue;
    if (first - (line + 1) <= indent) return line;
  }
  return text.size();
}
}  // namespace

namespace {
/// The camera section's rate_hz set to `hz`; false where the config has no
/// such camera or it has no rate.
bool setCameraRate(std::string& config_text, const std::string& camera, double hz) {
  const auto section = config_text.find(camera);
  const auto end = section == std::string::npos ? section : blockEnd(config_text, section + 1, 2);
  const std::string key = "\n    rate_hz: ";
  const auto rate = section == std::string::npos ? section : config_text.find(key, section);
  if (rate == std::string::npos || rate >= end) return false;
  const auto value = rate + key.size();
  const auto value_end = config_text.find_first_of(" #\n", value);
  config_text.replace(value, value_end - value, std::to_string(hz));
  return true;
}

constexpr const char* kCameraSections[] = {"\n  visual_camera:\n", "\n  thermal_camera:\n"};
}  // namespace

std::string withVisualCameraRate(std::string config_text, double hz) {
  if (!setCameraRate(config_text, kCameraSections[0], hz)) {
    std::fprintf(stderr, "withVisualCameraRate: no rate_hz under 'visual_camera' in the config\n");
    std::abort();
  }
  return config_text;
}

std::string withCameraRate(std::string config_text, double hz) {
  for (const std::string camera : kCameraSections) {
    if (!setCameraRate(config_text, camera, hz)) {
      std::fprintf(stderr, "withCameraRate: no rate_hz under '%s' in the config\n", camera.c_str() + 1);
      std::abort();
    }
  }
  return config_text;
}

std::string camerasSlowedUnderSanitizer(std::string config_text) {
  return kSanitizedBuild ? withCameraRate(std::move(config_text), 1.0) : config_text;
}

namespace {
/// Under a sanitizer the people detector takes about 0.8 s a frame (ASan,
/// -O1, no vector clones), which would make every mission here several
/// times slower than its timeout; these tests run without it there. The
/// detection stage itself runs under the sanitizers in unit_daemon. The
/// cameras run at 1 Hz there unless a test asks for the configured rates:
/// a rendered 640x480 frame takes about 0.25 s under ASan, so at 15 Hz the
/// renderer was most of every ASan mission's time.
std::string configForThisBuild(const DaemonProcess::Options& options, const std::string& dir) {
  if (!kSanitizedBuild) return options.config;
  std::string text = readWholeFile(options.config);
  const std::filesystem::path copy = dir + "/config-for-this-build.yaml";
  bool changed = false;
  const std::string enabled = "  people:\n    enabled: true";
  const auto at = text.find(enabled);
  if (at != std::string::npos) {
    text.replace(at, enabled.size(), "  people:\n    enabled: false");
    changed = true;
  }
  if (options.camera_rates == DaemonProcess::CameraRates::kOneHertzUnderSanitizer) {
    for (const std::string camera : kCameraSections) changed = setCameraRate(text, camera, 1.0) || changed;
  }
  if (!changed) return options.config;
  // The copy lives elsewhere: the files it names must not be relative.
  const std::string folder = std::filesystem::path(options.config).parent_path().string() + "/";
  const std::string key = "scenario: ";
  const auto s = text.find(key);
  if (s != std::string::npos && text.compare(s + key.size(), 8, "builtin:") != 0 && text[s + key.size()] != '/') {
    text.insert(s + key.size(), folder);
  }
  const std::string robot = "\nrobot_description: ";
  const auto r = text.find(robot);
  if (r != std::string::npos && text[r + robot.size()] != '/') text.insert(r + robot.size(), folder);
  std::ofstream(copy) << text;
  return copy.string();
}
}  // namespace

std::string configForThisBuild(const std::string& config, const std::string& dir) {
  DaemonProcess::Options options;
  options.config = config;
  return configForThisBuild(options, dir);
}

DaemonProcess::DaemonProcess(Options options)
    : root_(options.outputs_root.empty() ? dir_.path() : options.outputs_root) {
  const std::string config = configForThisBuild(options, dir_.path());
  std::vector<std::string> argv{USARD_BIN, "--config", config, "--outputs", root_};
  argv.insert(argv.end(), options.extra_args.begin(), options.extra_args.end());
  pid_ = spawn(argv, options.env, dir_.path() + "/stdout.log", dir_.path() + "/stderr.log");
}

DaemonProcess::~DaemonProcess() {
  if (!exit_status_ && pid_ > 0) {
    ::kill(pid_, SIGKILL);
    waitPid(pid_, std::chrono::seconds(5));
  }
}

bool DaemonProcess::waitForSocket(std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (request({{"cmd", "status"}})) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

std::optional<int> DaemonProcess::waitExit(std::chrono::milliseconds timeout) {
  if (exit_status_) return exit_status_;
  exit_status_ = waitPid(pid_, timeout);
  return exit_status_;
}

void DaemonProcess::sendSignal(int sig) const {
  ::kill(pid_, sig);
}

bool DaemonProcess::running() {
  return !waitExit(std::chrono::milliseconds(0)).has_value();
}

CommandResult DaemonProcess::usarctl(const std::vector<std::string>& args, std::chrono::milliseconds timeout) const {
  std::vector<std::string> argv{USARCTL_BIN, "--socket", socketPath()};
  argv.insert(argv.end(), args.begin(), args.end());
  return runCommand(argv, timeout);
}

std::optional<nlohmann::json> DaemonProcess::request(const nlohmann::json& req) const {
  auto r = usarctl::request(socketPath(), req, std::chrono::seconds(5));
  if (!r) return std::nullopt;
  return *r;
}

std::string DaemonProcess::stderrText() const {
  return readWholeFile(dir_.path() + "/stderr.log");
}

}  // namespace usard::testing
