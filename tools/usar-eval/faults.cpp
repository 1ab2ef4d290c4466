// usar-eval faults: the fault matrix. Each cell is one simulated mission of
// usard with one fault injected into one motion sensor, scored against the
// simulator's ground truth and against the same mission without the fault:
// ATE and largest error (with loop closure, and without it, so that loop
// closure cannot hide the damage), how much more wall the map holds than the
// fault-free map (a doubled room shows as far more occupied cells), and when
// usard noticed and when it trusted the sensor again, read from its log.

#include "faults.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "run_usard.hpp"
#include "usard/tools/mission_outputs.hpp"

namespace usard::tools {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Mission {
  std::string scenario;  ///< name, e.g. room
  std::string config;    ///< the shipped config it starts from
  double duration_s{30};
};

Mission missionFor(const std::string& scenario) {
  if (scenario == "room") return {scenario, "config/sim-room.yaml", 30.0};
  if (scenario == "office-loop") return {scenario, "config/sim.yaml", 215.0};
  return {scenario, "config/sim.yaml", 120.0};
}

struct Fault {
  std::string device;  ///< empty: none
  std::string mode;
  double at_s{0};
  double duration_s{0};
};

/// The scenario with the fault added to sensors.<device>.faults, written
/// beside the run; relative paths in it still resolve (they are made
/// absolute against the shipped scenario's folder where there are any).
std::string writeScenario(const fs::path& shipped, const Fault& fault, const fs::path& dir) {
  YAML::Node doc = YAML::LoadFile(shipped.string());
  if (!fault.device.empty()) {
    YAML::Node f;
    f["mode"] = fault.mode;
    f["at_s"] = fault.at_s;
    f["duration_s"] = fault.duration_s;
    doc["sensors"][fault.device]["faults"].push_back(f);
  }
  YAML::Emitter out;
  out << doc;
  const fs::path path = dir / "scenario.yaml";
  std::ofstream(path) << out.c_str() << "\n";
  return path.string();
}

/// The shipped config, on the given scenario, as fast as possible; cameras
/// at 1 Hz and no people detection (they do not feed the pose, and the
/// matrix then runs in minutes).
std::string writeConfig(const fs::path& shipped, const std::string& scenario, bool loop_closure, std::uint64_t seed,
                        const fs::path& dir) {
  YAML::Node doc = YAML::LoadFile(shipped.string());
  doc["simulation"]["scenario"] = scenario;
  // The copy lives elsewhere: the robot description it names beside itself
  // must be found from there.
  if (const YAML::Node robot = doc["robot_description"]; robot.IsDefined() && robot.IsScalar()) {
    const fs::path named(robot.Scalar());
    if (named.is_relative()) doc["robot_description"] = (shipped.parent_path() / named).string();
  }
  doc["simulation"]["seed"] = seed;
  doc["simulation"]["at_mission_end"] = "exit";
  doc["slam"]["loop_closure"] = loop_closure;
  doc["devices"]["visual_camera"]["rate_hz"] = 1.0;
  doc["devices"]["thermal_camera"]["rate_hz"] = 1.0;
  doc["detection"]["people"]["enabled"] = false;
  doc["outputs"]["autosave_period_s"] = 0;
  YAML::Emitter out;
  out << doc;
  const fs::path path = dir / "config.yaml";
  std::ofstream(path) << out.c_str() << "\n";
  return path.string();
}

struct Outcome {
  int exit_code{-1};
  double ate_m{NAN}, max_m{NAN};
  std::optional<std::size_t> occupied_cells;  ///< none: no map was saved
  std::optional<double> detected_s;           ///< when usard first said something of the device
  std::optional<double> recovered_s;          ///< when it trusted it again
  std::string first_event;
};

/// When fusion noticed `device` (fell silent or turned suspect, by sample
/// time) at or after `from_s`, and when it last came back, from the final
/// status.json (slam.input_health).
void readInputHealth(const fs::path& status_file, const std::string& device, double from_s, Outcome& o) {
  const auto status = nlohmann::json::parse(slurp(status_file), nullptr, false);
  if (status.is_discarded()) return;
  const auto health = status.value("slam", nlohmann::json::object())
                          .value("input_health", nlohmann::json::object())
                          .value(device, nlohmann::json::object());
  const auto at = [&](const char* key) -> std::optional<double> {
    const auto it = health.find(key);
    if (it == health.end() || !it->is_number()) return std::nullopt;
    return it->get<double>();
  };
  for (const char* key : {"first_silent_s", "first_suspect_s"}) {
    const auto t = at(key);
    if (t && *t + 0.5 >= from_s && (!o.detected_s || *t < *o.detected_s)) {
      o.detected_s = t;
      o.first_event = std::string(key) == "first_silent_s" ? "silent" : "suspect";
    }
  }
  if (!o.detected_s) return;
  for (const char* key : {"resumed_s", "trusted_again_s"}) {
    const auto t = at(key);
    if (t && *t >= *o.detected_s && (!o.recovered_s || *t > *o.recovered_s)) o.recovered_s = t;
  }
  if (health.value("silent", false) || health.value("suspect", false)) o.recovered_s.reset();  // not by the end
}

Outcome runCell(const FaultMatrixArgs& args, const Mission& mission, const Fault& fault, bool loop_closure,
                const fs::path& dir) {
  fs::create_directories(dir);
  const fs::path source(args.source_dir);
  const std::string scenario =
      writeScenario(source / "config" / "scenarios" / (mission.scenario + ".yaml"), fault, dir);
  const std::string config = writeConfig(source / mission.config, scenario, loop_closure, args.seed, dir);
  Outcome o;
  o.exit_code = runUsard(args.usard,
                         {"--config", config, "--outputs", (dir / "out").string(), "--speed", "0", "--duration",
                          fmt::format("{}", mission.duration_s)},
                         dir / "usard.log");
  const fs::path run = dir / "out" / "latest";
  if (const auto truth = compareWithTruth(run.string())) {
    o.ate_m = truth->ate.rmse_m;
    o.max_m = truth->ate.max_m;
  }
  o.occupied_cells = occupiedMapCells(run.string());
  if (!fault.device.empty()) readInputHealth(run / "status.json", fault.device, fault.at_s, o);
  return o;
}

std::string seconds(const std::optional<double>& t, double since) {
  return t ? fmt::format("{:.1f}", *t - since) : std::string("-");
}

}  // namespace

int runFaultMatrix(const FaultMatrixArgs& args) {
  const bool keep = !args.out.empty();
  const fs::path root =
      keep ? fs::path(args.out) : fs::temp_directory_path() / fmt::format("usar-eval-faults-{}", ::getpid());
  fs::create_directories(root);
  bool all_ok = true;
  std::cout << "fault matrix: each fault starts " << 100 * args.fault_at_fraction << "% into the mission and lasts "
            << args.fault_duration_s << " s; seed " << args.seed << "\n"
            << "bound: ATE within 2x the fault-free run + 0.05 m; map: occupied cells within 1.25x the fault-free "
               "map\ndetect/recover: seconds after the fault's start / end, by sample time, that fusion found the "
               "device silent or\n"
               "suspect / had it back (-: never; faults that do no harm need not be noticed)\n";
  for (const auto& name : args.scenarios) {
    const Mission mission = missionFor(name);
    std::map<bool, Outcome> base;
    std::vector<bool> lc_modes{true};
    if (args.without_loop_closure) lc_modes.push_back(false);
    for (bool lc : lc_modes) {
      base[lc] = runCell(args, mission, {}, lc, root / name / (lc ? "none" : "none-nolc"));
    }
    std::cout << fmt::format("\n{}: {:.0f} s mission; fault-free ATE {:.3f} m (max {:.3f}) with loop closure{}\n", name,
                             mission.duration_s, base[true].ate_m, base[true].max_m,
                             args.without_loop_closure
                                 ? fmt::format(", {:.3f} m (max {:.3f}) without", base[false].ate_m, base[false].max_m)
                                 : "");
    std::cout << fmt::format("  {:<15} {:<13} {:>8} {:>8} {:>8} {:>9} {:>7} {:>7} {:>8} {:<8} {}\n", "device", "mode",
                             "ATE m", "max m", "bound m", "noLC ATE", "map", "detect", "recover", "seen as", "verdict");
    for (const auto& device : args.devices) {
      for (const auto& mode : args.modes) {
        const Fault fault{device, mode, args.fault_at_fraction * mission.duration_s, args.fault_duration_s};
        const fs::path cell = root / name / (device + "-" + mode);
        const Outcome with = runCell(args, mission, fault, true, cell);
        std::optional<Outcome> without;
        if (args.without_loop_closure) without = runCell(args, mission, fault, false, cell / "nolc");
        const double bound = 2.0 * base[true].ate_m + 0.05;
        const double bound_nolc = args.without_loop_closure ? 2.0 * base[false].ate_m + 0.05 : INFINITY;
        // NaN (no map in either run) fails the cell.
        const double map_ratio =
            with.occupied_cells && base[true].occupied_cells.value_or(0) > 0
                ? static_cast<double>(*with.occupied_cells) / static_cast<double>(*base[true].occupied_cells)
                : NAN;
        const bool ok = with.exit_code == 0 && with.ate_m <= bound && (!without || without->ate_m <= bound_nolc) &&
                        map_ratio <= 1.25;
        all_ok = all_ok && ok;
        std::cout << fmt::format(
            "  {:<15} {:<13} {:>8.3f} {:>8.3f} {:>8.3f} {:>9} {:>6.2f}x {:>7} {:>8} {:<8} {}\n", device, mode,
            with.ate_m, with.max_m, bound, without ? fmt::format("{:.3f}", without->ate_m) : std::string("-"),
            map_ratio, seconds(with.detected_s, fault.at_s), seconds(with.recovered_s, fault.at_s + fault.duration_s),
            with.first_event.empty() ? "-" : with.first_event,
            ok ? "ok" : (with.exit_code != 0 ? fmt::format("FAIL (exit {})", with.exit_code) : std::string("FAIL")));
        std::cout.flush();
      }
    }
  }
  if (!keep) {
    std::error_code ec;
    fs::remove_all(root, ec);
  } else {
    std::cout << "\nruns, with their logs and outputs: " << root.string() << "\n";
  }
  std::cout << (all_ok ? "\nevery cell within its bound\n" : "\ncells marked FAIL are outside their bound\n");
  return all_ok ? 0 : 1;
}

}  // namespace usard::tools
