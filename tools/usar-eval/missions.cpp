// usar-eval missions: the paper's full-system table. Each row is one way
// the world model takes the detectors' hypotheses (visual only, thermal
// only, both; negative evidence on or off); each cell one simulated mission
// per scenario and seed, scored by the full-system rule (an estimate within
// 1 m finds a victim once, ranked by confidence). For the full system it
// also says, for every victim it did not find, which stage lost it.

#include "missions.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "run_usard.hpp"
#include "victims.hpp"

namespace usard::tools {
namespace {

namespace fs = std::filesystem;

struct Variant {
  std::string name;
  bool visual{true}, thermal{true}, negative_evidence{true};
};

const std::vector<Variant> kVariants{
    {"visual only", true, false, true},     {"visual only", true, false, false},
    {"thermal only", false, true, true},    {"thermal only", false, true, false},
    {"visual + thermal", true, true, true}, {"visual + thermal", true, true, false},
};

double missionSeconds(const std::string& scenario) {
  if (scenario == "office-loop") return 225.0;  // the loop takes about 215 s
  if (scenario == "rescue-arena") return 120.0;
  return 150.0;
}

/// config/sim.yaml on `scenario`, as fast as possible, with the variant's
/// world model; written beside the run.
std::string writeConfig(const MissionsArgs& args, const std::string& scenario, std::uint64_t seed, const Variant& v,
                        const fs::path& dir) {
  const fs::path shipped = fs::path(args.source_dir) / "config" / "sim.yaml";
  YAML::Node doc = YAML::LoadFile(shipped.string());
  doc["simulation"]["scenario"] = (fs::path(args.source_dir) / "config" / "scenarios" / (scenario + ".yaml")).string();
  if (const YAML::Node robot = doc["robot_description"]; robot.IsDefined() && robot.IsScalar()) {
    const fs::path named(robot.Scalar());
    if (named.is_relative()) doc["robot_description"] = (shipped.parent_path() / named).string();
  }
  doc["simulation"]["seed"] = seed;
  doc["simulation"]["at_mission_end"] = "exit";
  doc["outputs"]["autosave_period_s"] = 0;
  doc["world_model"]["use_visual"] = v.visual;
  doc["world_model"]["use_thermal"] = v.thermal;
  doc["world_model"]["negative_evidence"] = v.negative_evidence;
  // The people detector costs most of a mission: without the visual camera
  // in the model it is not run.
  if (!v.visual) doc["detection"]["people"]["enabled"] = false;
  YAML::Emitter out;
  out << doc;
  const fs::path path = dir / "config.yaml";
  std::ofstream(path) << out.c_str() << "\n";
  return path.string();
}

struct Run {
  std::string scenario;
  std::uint64_t seed{0};
  std::size_t variant{0};
  fs::path dir;
  int exit_code{-1};
  std::optional<VictimScore> score;
  std::string error;
};

/// Which stage lost a victim the full system did not find, from the run's
/// detections.jsonl and victims.json.
std::string lossStage(const fs::path& run, const nlohmann::json& victim, double radius) {
  const auto pos = victim.value("position_map", nlohmann::json::array());
  if (pos.size() != 3) return "?";
  const double vx = pos[0].get<double>(), vy = pos[1].get<double>();
  std::ifstream in(run / "detections.jsonl");
  std::size_t near = 0, bearing_only = 0, low_weight = 0;
  std::map<std::uint32_t, int> objects;  // objects the near hypotheses went to
  for (std::string line; std::getline(in, line);) {
    const auto r = nlohmann::json::parse(line, nullptr, false);
    if (r.is_discarded() || !r.contains("t") || r.value("class", "") != "victim") continue;
    const auto at = r.value("map_xyz", nlohmann::json());
    if (!at.is_array() || at.size() != 3) {
      // A bearing-only hypothesis whose ray (from the robot, camera offset
      // neglected) passes within the radius of the victim, in front.
      const auto robot = r.value("robot", nlohmann::json::array());
      if (r.value("distance", "") == "none" && robot.size() == 3) {
        const double heading = robot[2].get<double>() + r["z"].value("bearing_rad", 0.0);
        const double dx = vx - robot[0].get<double>(), dy = vy - robot[1].get<double>();
        const double along = dx * std::cos(heading) + dy * std::sin(heading);
        const double across = std::abs(-dx * std::sin(heading) + dy * std::cos(heading));
        if (along > 0.0 && along < 15.0 && across <= radius) ++bearing_only;
      }
      continue;
    }
    if (std::hypot(at[0].get<double>() - vx, at[1].get<double>() - vy) > radius) continue;
    ++near;
    if (r.value("outcome", "") == "low_weight") ++low_weight;
    if (r["object"].is_number()) ++objects[r["object"].get<std::uint32_t>()];
  }
  if (near == 0) {
    return bearing_only > 0
               ? fmt::format(
                     "no distance: {} bearing-only hypotheses point at it, none placed "
                     "within 1 m (bearing-only hypotheses make an object only by triangulation, off by default)",
                     bearing_only)
               : "not detected: no hypothesis near it nor pointing at it (never in view, or missed)";
  }
  if (objects.empty()) return fmt::format("{} hypotheses within 1 m, all too weak (low score)", near);
  return fmt::format(
      "{} hypotheses within 1 m went to {} objects that ended more than 1 m away "
      "(association or distance)",
      near, objects.size());
}

}  // namespace

int runMissions(const MissionsArgs& args) {
  const bool keep = !args.out.empty();
  const fs::path root =
      keep ? fs::path(args.out) : fs::temp_directory_path() / fmt::format("usar-eval-missions-{}", ::getpid());
  fs::create_directories(root);
  std::vector<Run> runs;
  for (const auto& scenario : args.scenarios) {
    for (const auto seed : args.seeds) {
      for (std::size_t v = 0; v < kVariants.size(); ++v) {
        Run r;
        r.scenario = scenario;
        r.seed = seed;
        r.variant = v;
        r.dir = root / scenario / fmt::format("seed{}", seed) /
                fmt::format("{}-{}", kVariants[v].visual ? (kVariants[v].thermal ? "both" : "visual") : "thermal",
                            kVariants[v].negative_evidence ? "ne" : "none");
        runs.push_back(r);
      }
    }
  }
  std::cout << fmt::format("{} missions ({} scenarios x {} seeds x {} variants), {} at a time; runs in {}\n",
                           runs.size(), args.scenarios.size(), args.seeds.size(), kVariants.size(), args.jobs,
                           root.string());
  std::mutex print;
  std::size_t done = 0;
  const auto runOne = [&](Run& r) {
    if (args.rescore) {
      r.exit_code = fs::exists(r.dir / "out" / "latest" / "victims.json") ? 0 : -1;
    } else {
      fs::create_directories(r.dir);
      const std::string config = writeConfig(args, r.scenario, r.seed, kVariants[r.variant], r.dir);
      r.exit_code = runUsard(args.usard,
                             {"--config", config, "--outputs", (r.dir / "out").string(), "--speed", "0", "--duration",
                              fmt::format("{}", missionSeconds(r.scenario))},
                             r.dir / "usard.log");
    }
    VictimEvalArgs e;
    e.estimate = (r.dir / "out" / "latest" / "victims.json").string();
    e.truth = (r.dir / "out" / "latest" / "truth.json").string();
    e.threshold = args.threshold;
    r.score = scoreVictims(e, &r.error);
    std::lock_guard lock(print);
    ++done;
    std::cout << fmt::format("  [{}/{}] {} seed {} {:<16} {:<9} exit {} AP {:.3f}\n", done, runs.size(), r.scenario,
                             r.seed, kVariants[r.variant].name,
                             kVariants[r.variant].negative_evidence ? "neg.ev." : "no neg.ev", r.exit_code,
                             r.score ? r.score->average_precision : NAN);
    std::cout.flush();
  };
  // A simple pool: `jobs` missions at once.
  std::size_t next = 0;
  std::mutex take;
  std::vector<std::future<void>> workers;
  for (int j = 0; j < std::max(1, args.jobs); ++j) {
    workers.push_back(std::async(std::launch::async, [&] {
      for (;;) {
        std::size_t i = 0;
        {
          std::lock_guard lock(take);
          if (next >= runs.size()) return;
          i = next++;
        }
        runOne(runs[i]);
      }
    }));
  }
  for (auto& w : workers) w.get();

  bool all_ran = true;
  for (const auto& scenario : args.scenarios) {
    std::cout << fmt::format(
        "\n{}: mean over seeds {} (AP and recall by the full-system rule; FP: false positives per mission at "
        "confidence >= {:.2f}; error: mean distance of the found victims)\n",
        scenario, fmt::join(args.seeds, ", "), args.threshold);
    std::cout << fmt::format("  {:<18} {:<10} {:>6} {:>7} {:>10} {:>10} {:>8} {:>9}\n", "world model", "neg. ev.", "AP",
                             "recall", "recall@th", "prec@th", "FP", "error m");
    for (std::size_t v = 0; v < kVariants.size(); ++v) {
      double ap = 0, recall = 0, recall_th = 0, precision_th = 0, fp = 0, error = 0;
      int n = 0, n_error = 0;
      for (const Run& r : runs) {
        if (r.scenario != scenario || r.variant != v) continue;
        if (!r.score) {
          all_ran = false;
          continue;
        }
        ++n;
        ap += r.score->average_precision;
        recall += r.score->max_recall;
        recall_th += r.score->recall_at_threshold;
        precision_th += r.score->precision_at_threshold;
        fp += static_cast<double>(r.score->false_positives_at_threshold);
        if (std::isfinite(r.score->mean_error_m)) {
          error += r.score->mean_error_m;
          ++n_error;
        }
      }
      const double k = std::max(1, n);
      std::cout << fmt::format(
          "  {:<18} {:<10} {:>6.3f} {:>7.3f} {:>10.3f} {:>10.3f} {:>8.1f} {:>9}{}\n", kVariants[v].name,
          kVariants[v].negative_evidence ? "on" : "off", ap / k, recall / k, recall_th / k, precision_th / k, fp / k,
          n_error > 0 ? fmt::format("{:.2f}", error / n_error) : std::string("-"),
          n < static_cast<int>(args.seeds.size()) ? fmt::format("  ({} of {} runs scored)", n, args.seeds.size()) : "");
    }
    // The full system's losses, victim by victim.
    std::cout << "  victims the full system (visual + thermal, negative evidence) did not find:\n";
    bool any = false;
    for (const Run& r : runs) {
      if (r.scenario != scenario || r.variant != 4 || !r.score) continue;
      const fs::path out = r.dir / "out" / "latest";
      const auto truth = nlohmann::json::parse(std::ifstream(out / "truth.json"), nullptr, false);
      for (const auto& o : r.score->report["objects"]) {
        if (!o["found_by"].is_null()) continue;
        any = true;
        nlohmann::json victim;
        for (const auto& t : truth.value("victims", nlohmann::json::array())) {
          if (t.value("id", "") == o.value("id", "")) victim = t;
        }
        std::cout << fmt::format("    seed {} {} ({}): {}\n", r.seed, o.value("id", "?"), o.value("posture", "?"),
                                 lossStage(out, victim, 1.0));
      }
    }
    if (!any) std::cout << "    none\n";
  }
  for (const Run& r : runs) {
    if (!r.score) std::cout << fmt::format("\n{}: not scored: {} (exit {})\n", r.dir.string(), r.error, r.exit_code);
  }
  if (!keep) {
    std::error_code ec;
    fs::remove_all(root, ec);
  }
  return all_ran ? 0 : 1;
}

}  // namespace usard::tools
