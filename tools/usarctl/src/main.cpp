#include <unistd.h>

#include <chrono>
#include <csignal>
#include <iostream>
#include <set>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "usard/usarctl/client.hpp"

using usard::usarctl::ExitCode;

namespace {
volatile std::sig_atomic_t g_interrupted = 0;
void onInterrupt(int) {
  g_interrupted = 1;
}

int run(const std::string& socket, const std::string& cmd, bool json, std::chrono::milliseconds timeout, bool color,
        const nlohmann::json& args = nlohmann::json::object()) {
  nlohmann::json message = {{"cmd", cmd}};
  if (!args.empty()) message["args"] = args;
  auto reply = usard::usarctl::request(socket, message, timeout);
  if (!reply) {
    std::cerr << "usarctl: " << reply.error().message << "\n";
    return reply.error().code;
  }
  const nlohmann::json& r = *reply;
  if (!r.value("ok", false)) {
    const auto err = r.value("error", nlohmann::json::object());
    if (json) std::cout << r.dump() << "\n";
    std::cerr << "usarctl: usard answered with an error: " << err.value("code", "?") << ": " << err.value("message", "")
              << "\n";
    return ExitCode::kDaemonError;
  }
  if (json) {
    std::cout << r.dump() << "\n";
  } else if (cmd == "status") {
    std::cout << usard::usarctl::formatStatus(r["result"], color);
  } else if (cmd == "pose") {
    std::cout << usard::usarctl::formatPose(r["result"]);
  } else if (cmd == "victims" || cmd == "hazmats") {
    std::cout << usard::usarctl::formatObjects(r["result"], cmd);
  } else if (cmd == "confirm" || cmd == "discard") {
    const auto& result = r["result"];
    std::cout << "object " << result.value("id", 0) << " is now " << result.value("state", std::string("?")) << "\n";
  } else {
    std::cout << r["result"].dump(2) << "\n";
  }
  return ExitCode::kOk;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"usarctl: query and control a running usard"};
  std::string socket = usard::usarctl::defaultSocketPath();
  bool json = false;
  int timeout_ms = 3000;
  double interval_s = 1.0;
  cli.add_option("-s,--socket", socket, "status socket (default: $USARD_SOCKET or /run/usard/usard.sock)");
  cli.add_flag("--json", json, "print the raw JSON reply");
  cli.add_option("--timeout-ms", timeout_ms, "how long to wait for a reply")->check(CLI::Range(1, 600000));
  cli.set_version_flag("--version", std::string("usarctl ") + USARD_VERSION);
  cli.require_subcommand(1);
  for (const char* name : {"status", "pose", "victims", "hazmats", "save", "shutdown"}) {
    cli.add_subcommand(name, std::string("send '") + name + "' to usard");
  }
  std::uint32_t object_id = 0;
  cli.add_subcommand("confirm", "confirm an object (a victim or hazmat sign): the operator's final verdict")
      ->add_option("ID", object_id, "the object's id (usarctl victims)")
      ->required()
      ->check(CLI::Range(1U, 0xffffffffU));
  cli.add_subcommand("discard", "discard an object as a false alarm: the operator's final verdict")
      ->add_option("ID", object_id, "the object's id (usarctl victims)")
      ->required()
      ->check(CLI::Range(1U, 0xffffffffU));
  auto* watch =
      cli.add_subcommand("watch", "refresh the status (with the object count and the newest object) until Ctrl-C");
  watch->add_option("-n,--interval", interval_s, "seconds between refreshes")->check(CLI::Range(0.1, 3600.0));
  // An unknown word where the command goes is named, not taken for a
  // missing command ("A subcommand is required").
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-s" || arg == "--socket" || arg == "--timeout-ms") {
      ++i;  // the option's value
      continue;
    }
    if (arg.empty() || arg[0] == '-') continue;
    static const std::set<std::string> kCommands{"status",  "pose", "victims",  "hazmats", "confirm",
                                                 "discard", "save", "shutdown", "watch"};
    if (kCommands.count(arg) == 0) {
      std::cerr << "usarctl: unknown command '" << arg
                << "'; commands: status, pose, victims, hazmats, confirm, discard, save, shutdown, watch (usarctl "
                   "--help)\n";
      return ExitCode::kUsage;
    }
    break;
  }
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = cli.exit(e);
    return rc == 0 ? 0 : ExitCode::kUsage;
  }
  const std::string cmd = cli.get_subcommands().front()->get_name();
  const bool tty = ::isatty(STDOUT_FILENO) == 1;
  const auto timeout = std::chrono::milliseconds(timeout_ms);
  if (cmd == "confirm" || cmd == "discard") return run(socket, cmd, json, timeout, false, {{"id", object_id}});
  if (cmd != "watch") return run(socket, cmd, json, timeout, tty && !json);

  std::signal(SIGINT, onInterrupt);
  std::signal(SIGTERM, onInterrupt);
  int rc = ExitCode::kOk;
  while (g_interrupted == 0) {
    if (tty) std::cout << "\033[H\033[2J";
    rc = run(socket, "status", json, timeout, tty && !json);
    std::cout.flush();
    if (rc != ExitCode::kOk) return rc;
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(interval_s);
    while (g_interrupted == 0 && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  return rc;
}
