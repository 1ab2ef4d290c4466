// usar-eval: evaluations of the world model's parts.
//   usar-eval slam --estimate TRAJ --reference REF
//       relative pose error (K = 1, 10, 50) and absolute trajectory error
//   usar-eval slam --carmen-suite DIR [--out DIR]
//       runs the SLAM on every noisy-odometry log in DIR and prints the
//       table of the issue against hector_mapping's measured reference
//   usar-eval detect --video V --gt gt.txt [--detector default|daimler]
//       single-frame detection AP for OpenCV's HOG and ours (and a det.txt),
//       window-level parity of ours with OpenCV's, a precision-recall PNG

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "detect.hpp"
#include "exit_codes.hpp"
#include "faults.hpp"
#include "missions.hpp"
#include "usard/core/slam/timestamps.hpp"
#include "usard/core/slam/trajectory_metrics.hpp"
#include "usard/hal/sim/scenario_generator.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/tools/offline_slam.hpp"
#include "usard/tools/progress_bar.hpp"
#include "usard/tools/simulated_log.hpp"
#include "usard/tools/slam_cli.hpp"
#include "victims.hpp"

namespace fs = std::filesystem;
using usard::tools::kExitDataError;
using usard::tools::kExitIo;
using usard::tools::kExitNoInput;
using usard::tools::TimedPose;

namespace {

/// hector_mapping at its node defaults on the same noisy odometry, ATE [m],
/// seeds 1-5 (measured by whoever filed the SLAM issue).
const std::map<std::string, std::array<double, 5>> kHectorAte = {
    {"intel", {0.11, 3.41, 3.58, 0.14, 0.15}},
    {"aces", {1.63, 7.73, 4.59, 0.32, 1.55}},
    {"freiburg-079", {0.076, 0.078, 0.079, 0.080, 0.079}},
};
constexpr double kGoalAte = 0.08;
constexpr double kGoalRpe1 = 0.03;

struct Evaluation {
  std::array<usard::slam::RelativePoseError, 3> rpe;
  usard::slam::AbsoluteTrajectoryError ate;
  /// The tenth of the run with the most squared error.
  usard::slam::ErrorStretch worst;
};

/// Pairs estimate and reference poses by time (the nearest within 5 ms),
/// or by index when the times cannot be used (said on stderr).
std::optional<std::string> align(const std::vector<TimedPose>& estimate, const std::vector<TimedPose>& reference,
                                 std::vector<usard::Pose2D>& est, std::vector<usard::Pose2D>& ref) {
  est.clear();
  ref.clear();
  std::vector<double> te, tr;
  for (const auto& p : estimate) te.push_back(p.time_s);
  for (const auto& p : reference) tr.push_back(p.time_s);
  const usard::slam::PosePairing pairing = usard::slam::pairPoses(te, tr, 0.005);
  if (!pairing.error.empty()) return pairing.error;
  if (pairing.by_index) std::cerr << "usar-eval: " << pairing.note << '\n';
  for (const auto& [i, j] : pairing.pairs) {
    est.push_back(estimate[i].pose);
    ref.push_back(reference[j].pose);
  }
  return std::nullopt;
}

Evaluation evaluate(const std::vector<usard::Pose2D>& est, const std::vector<usard::Pose2D>& ref) {
  Evaluation e;
  const std::array<int, 3> ks{1, 10, 50};
  for (std::size_t i = 0; i < ks.size(); ++i) e.rpe[i] = usard::slam::relativePoseError(est, ref, ks[i]);
  e.ate = usard::slam::absoluteTrajectoryError(est, ref);
  e.worst = usard::slam::worstStretch(est, ref, e.ate.alignment, std::max<std::size_t>(1, est.size() / 10));
  return e;
}

void printEvaluation(const Evaluation& e) {
  for (const auto& r : e.rpe) {
    std::cout << fmt::format("RPE K={:<3} {:5} pairs  translation {:.4f} ± {:.4f} m  rotation {:.3f} ± {:.3f} deg\n",
                             r.k, r.pairs, r.translation_m.mean, r.translation_m.stddev, r.rotation_deg.mean,
                             r.rotation_deg.stddev);
  }
  std::cout << fmt::format("ATE       RMSE {:.4f} m  max {:.4f} m\n", e.ate.rmse_m, e.ate.max_m);
  std::cout << fmt::format("worst tenth: poses {}-{} hold {:.0f}% of the squared error; RMSE elsewhere {:.4f} m\n",
                           e.worst.begin, e.worst.end - 1, 100.0 * e.worst.share, e.worst.rmse_elsewhere_m);
}

int evaluateFiles(const std::string& estimate_path, const std::string& reference_path) {
  auto estimate = usard::tools::readTrajectoryFile(estimate_path);
  auto reference = usard::tools::readTrajectoryFile(reference_path);
  for (const auto* r : {&estimate, &reference}) {
    if (!*r) {
      std::cerr << "usar-eval: " << r->error().message << '\n';
      return r->error().code == usard::Error::Code::kUnavailable ? kExitNoInput : kExitDataError;
    }
  }
  std::vector<usard::Pose2D> est, ref;
  if (auto why = align(*estimate, *reference, est, ref)) {
    std::cerr << "usar-eval: " << *why << '\n';
    return kExitDataError;
  }
  printEvaluation(evaluate(est, ref));
  return 0;
}

/// A scratch folder removed with everything in it when this goes out of
/// scope (none for an empty path: the user's --out stays).
struct RemovedAtExit {
  std::string dir;
  explicit RemovedAtExit(std::string folder) : dir(std::move(folder)) {}
  RemovedAtExit(const RemovedAtExit&) = delete;
  RemovedAtExit& operator=(const RemovedAtExit&) = delete;
  ~RemovedAtExit() {
    std::error_code ec;
    if (!dir.empty()) fs::remove_all(dir, ec);
  }
};

/// One run of the suite, in a child process of its own so that its peak
/// RSS is its own (wait4's ru_maxrss): it reads the log, runs the SLAM and
/// writes trajectory.txt and timing.json (and the maps with --out) into
/// `run_dir`. Returns the child's exit status (an exit code of this tool)
/// and its peak RSS in bytes.
std::pair<int, std::size_t> runOneInChild(const std::string& path, const std::string& run_dir, bool maps,
                                          const usard::tools::SlamCliOptions& cli) {
  std::cout.flush();
  std::cerr.flush();
  const pid_t pid = ::fork();
  if (pid < 0) {
    std::cerr << "usar-eval: fork: " << std::strerror(errno) << '\n';
    return {kExitIo, 0};
  }
  if (pid == 0) {
    const int rc = [&] {
      auto log = usard::tools::readCarmenFile(path);
      if (!log) {
        std::cerr << "usar-eval: " << log.error().message << '\n';
        return kExitNoInput;
      }
      const auto options = usard::tools::toOfflineOptions(cli);
      usard::slam::ScanMatchingFrontEnd front_end(options.front_end);
      usard::tools::ProgressBar bar(log->scans.size(), "scans");
      const auto result = usard::tools::runOfflineSlam(*log, options, front_end, [&](std::size_t n) { bar.update(n); });
      if (auto s = usard::tools::writeTrajectoryFile(run_dir + "/trajectory.txt", result.trajectory); !s) {
        std::cerr << "usar-eval: " << s.error().message << '\n';
        return kExitIo;
      }
      if (maps) {
        if (auto s = usard::tools::writeMaps(*result.map, result.trajectory, run_dir); !s) {
          std::cerr << "usar-eval: " << s.error().message << '\n';
          return kExitIo;
        }
      }
      if (auto s = usard::tools::writeRejectedClosures(result, run_dir + "/rejected-closures.txt"); !s) {
        std::cerr << "usar-eval: " << s.error().message << '\n';
        return kExitIo;
      }
      const nlohmann::json timing = usard::tools::timingSummary(result, front_end);
      std::ofstream(run_dir + "/timing.json") << timing.dump(2) << '\n';
      return 0;
    }();
    std::cout.flush();
    std::cerr.flush();
    ::_exit(rc);
  }
  int status = 0;
  rusage usage{};
  if (::wait4(pid, &status, 0, &usage) != pid) return {kExitIo, 0};
  const int rc = WIFEXITED(status) ? WEXITSTATUS(status) : kExitIo;
  if (WIFSIGNALED(status))
    std::cerr << "usar-eval: " << path << ": the run died of signal " << WTERMSIG(status) << '\n';
  return {rc, static_cast<std::size_t>(usage.ru_maxrss) * 1024};  // ru_maxrss is in KiB on Linux
}

int runSuite(const std::string& dir, const std::string& out, const usard::tools::SlamCliOptions& cli,
             const std::vector<std::string>& logs, const std::vector<int>& seeds) {
  struct Row {
    std::string log;
    int seed;
    Evaluation eval;
    double ms_per_scan;
    std::size_t searches;
    std::size_t degenerate;
    std::size_t ambiguous_searches;
    std::size_t peak_rss_bytes;
    std::size_t map_bytes;
    std::size_t graph_bytes;
    std::size_t closures;
    std::size_t ambiguous;
    std::size_t poor;
    std::size_t inconsistent;
  };
  std::vector<Row> rows;
  bool all_ok = true;
  // Without --out the runs' files go to a folder of this process's own.
  const std::string scratch = (fs::temp_directory_path() / fmt::format("usar-eval-suite-{}", ::getpid())).string();
  const RemovedAtExit cleanup{out.empty() ? scratch : std::string()};
  for (const auto& name : logs) {
    auto reference = usard::tools::readTrajectoryFile(dir + "/" + name + ".ref.txt");
    if (!reference) {
      std::cerr << "usar-eval: " << reference.error().message << '\n';
      return kExitNoInput;
    }
    for (int seed : seeds) {
      const std::string path = fmt::format("{}/{}-seed{}.log.gz", dir, name, seed);
      const std::string run_dir = fmt::format("{}/{}-seed{}", out.empty() ? scratch : out, name, seed);
      std::error_code ec;
      fs::create_directories(run_dir, ec);
      if (ec) {
        std::cerr << "usar-eval: " << run_dir << ": " << ec.message() << '\n';
        return kExitIo;
      }
      std::cerr << fmt::format("{} seed {}:\n", name, seed);
      const auto [rc, peak_rss] = runOneInChild(path, run_dir, !out.empty(), cli);
      if (rc != 0) return rc;
      auto trajectory = usard::tools::readTrajectoryFile(run_dir + "/trajectory.txt");
      if (!trajectory) {
        std::cerr << "usar-eval: " << trajectory.error().message << '\n';
        return kExitIo;
      }
      std::vector<usard::Pose2D> est, ref;
      if (auto why = align(*trajectory, *reference, est, ref)) {
        std::cerr << "usar-eval: " << path << ": " << *why << '\n';
        return kExitDataError;
      }
      nlohmann::json timing;
      try {
        timing = nlohmann::json::parse(std::ifstream(run_dir + "/timing.json"));
      } catch (const std::exception& e) {
        std::cerr << "usar-eval: " << run_dir << "/timing.json: " << e.what() << '\n';
        return kExitIo;
      }
      const nlohmann::json& loop = timing["loop_closure"];
      rows.push_back({name, seed, evaluate(est, ref), timing["front_end_ms"]["mean"].get<double>(),
                      timing["searches"].get<std::size_t>(), timing["degenerate_scans"].get<std::size_t>(),
                      timing["ambiguous_searches"].get<std::size_t>(), peak_rss,
                      timing["map"]["memory_bytes"].get<std::size_t>(), loop["memory_bytes"].get<std::size_t>(),
                      loop["loop_closures"].get<std::size_t>(), loop["ambiguous_closures"].get<std::size_t>(),
                      loop["poor_closures"].get<std::size_t>(), loop["rejected_closures"].get<std::size_t>()});
    }
  }
  std::cout << "\nATE [m] (usard / hector_mapping), goal <= " << kGoalAte << " m\n";
  std::cout << fmt::format("{:<14}", "log");
  for (int seed : seeds) std::cout << fmt::format(" | {:^15}", fmt::format("seed {}", seed));
  std::cout << '\n';
  for (const auto& name : logs) {
    std::cout << fmt::format("{:<14}", name);
    for (int seed : seeds) {
      for (const auto& r : rows) {
        if (r.log != name || r.seed != seed) continue;
        const bool ok = r.eval.ate.rmse_m <= kGoalAte;
        all_ok = all_ok && ok;
        const auto hector = kHectorAte.find(name);
        const std::string h = hector != kHectorAte.end() && seed >= 1 && seed <= 5
                                  ? fmt::format("{:.3f}", hector->second[static_cast<std::size_t>(seed - 1)])
                                  : "-";
        std::cout << fmt::format(" | {:>6.3f}{} / {:>5}", r.eval.ate.rmse_m, ok ? " " : "!", h);
      }
    }
    std::cout << '\n';
  }
  std::cout << "\nper run: RPE translation mean ± std [m] (K=1 goal <= " << kGoalRpe1
            << " m), rotation [deg], front end ms/scan\n";
  for (const auto& r : rows) {
    const bool ok = r.eval.rpe[0].translation_m.mean <= kGoalRpe1;
    all_ok = all_ok && ok;
    std::cout << fmt::format(
        "{:<14} seed {}  K=1 {:.4f}±{:.4f}{} {:.2f}±{:.2f}°  K=10 {:.4f}±{:.4f} {:.2f}°  K=50 {:.4f}±{:.4f} {:.2f}°  "
        "{:.3f} ms/scan, {} searches ({} ambiguous, not used), {} degenerate\n",
        r.log, r.seed, r.eval.rpe[0].translation_m.mean, r.eval.rpe[0].translation_m.stddev, ok ? " " : "!",
        r.eval.rpe[0].rotation_deg.mean, r.eval.rpe[0].rotation_deg.stddev, r.eval.rpe[1].translation_m.mean,
        r.eval.rpe[1].translation_m.stddev, r.eval.rpe[1].rotation_deg.mean, r.eval.rpe[2].translation_m.mean,
        r.eval.rpe[2].translation_m.stddev, r.eval.rpe[2].rotation_deg.mean, r.ms_per_scan, r.searches,
        r.ambiguous_searches, r.degenerate);
  }
  std::cout << "\nper run: peak RSS of the run's own process, the final map's memory (its log-odds, probability and "
               "bookkeeping arrays), their ratio, the pose graph's own memory at the end (scans, compact submaps, "
               "search pyramids)\n";
  for (const auto& r : rows) {
    const double mb = 1024.0 * 1024.0;
    std::cout << fmt::format(
        "{:<14} seed {}  peak RSS {:>8.1f} MB  map {:>7.1f} MB  ratio {:>5.1f}  graph {:>7.1f} MB\n", r.log, r.seed,
        static_cast<double>(r.peak_rss_bytes) / mb, static_cast<double>(r.map_bytes) / mb,
        static_cast<double>(r.peak_rss_bytes) / std::max(1.0, static_cast<double>(r.map_bytes)),
        static_cast<double>(r.graph_bytes) / mb);
  }
  std::cout << "\nper run: loop closures accepted, and rejected by reason (each one, with its scores, in the run's "
               "rejected-closures.txt with --out)\n";
  for (const auto& r : rows) {
    std::cout << fmt::format(
        "{:<14} seed {}  accepted {:>5}  rejected: ambiguous {:>5}  poor refinement {:>4}  inconsistent {:>4}\n", r.log,
        r.seed, r.closures - r.inconsistent, r.ambiguous, r.poor, r.inconsistent);
  }
  std::cout << "\nper run: where the ATE comes from: the tenth of the run (consecutive scans) with the most squared "
               "error after the fit; 10% means an even spread\n";
  for (const auto& r : rows) {
    std::cout << fmt::format("{:<14} seed {}  scans {:>4}-{:<4} hold {:>3.0f}%  ATE elsewhere {:.3f} m\n", r.log,
                             r.seed, r.eval.worst.begin, r.eval.worst.end - 1, 100.0 * r.eval.worst.share,
                             r.eval.worst.rmse_elsewhere_m);
  }
  std::vector<double> ates;
  for (const auto& r : rows) ates.push_back(r.eval.ate.rmse_m);
  std::sort(ates.begin(), ates.end());
  if (!ates.empty()) {
    const std::size_t n = ates.size();
    const double median = n % 2 == 1 ? ates[n / 2] : 0.5 * (ates[n / 2 - 1] + ates[n / 2]);
    const auto within =
        static_cast<std::size_t>(std::count_if(ates.begin(), ates.end(), [](double a) { return a <= kGoalAte; }));
    std::cout << fmt::format("\nover {} runs: ATE median {:.3f} m, max {:.3f} m, {} of {} within {} m\n", n, median,
                             ates.back(), within, n, kGoalAte);
  }
  std::cout << (all_ok ? "\nall runs meet the goal\n" : "\nruns marked ! miss the goal\n");
  return all_ok ? 0 : 1;
}

/// "2001-2020" or "1001,1005,1007" (or both, "1-3,9").
std::optional<std::vector<std::uint64_t>> parseSeedList(const std::string& text) {
  std::vector<std::uint64_t> seeds;
  std::stringstream parts(text);
  std::string part;
  while (std::getline(parts, part, ',')) {
    unsigned long long a = 0, b = 0;
    char dash = 0;
    std::istringstream in(part);
    if (!(in >> a)) return std::nullopt;
    if (in >> dash) {
      if (dash != '-' || !(in >> b) || b < a || b - a > 10000) return std::nullopt;
    } else {
      b = a;
    }
    for (unsigned long long v = a; v <= b; ++v) seeds.push_back(v);
  }
  if (seeds.empty()) return std::nullopt;
  return seeds;
}

/// The generated-building suite: for each building seed, usar-sim
/// generate's building and a CARMEN log of its robot path recorded as the
/// public logs were (usar-sim carmen), written into a suite directory that
/// runSuite then runs like the shared one. The log's beams, step and noise
/// vary from building to building, drawn from the building's seed.
int runGeneratedSuite(const std::string& out, const usard::tools::SlamCliOptions& cli,
                      const std::vector<std::uint64_t>& buildings) {
  const std::string dir = out.empty()
                              ? (fs::temp_directory_path() / fmt::format("usar-eval-buildings-{}", ::getpid())).string()
                              : out + "/logs";
  const RemovedAtExit cleanup{out.empty() ? dir : std::string()};
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    std::cerr << "usar-eval: " << dir << ": " << ec.message() << '\n';
    return kExitIo;
  }
  std::vector<std::string> names;
  std::cerr << "recording " << buildings.size() << " generated buildings\n";
  for (const std::uint64_t seed : buildings) {
    const auto generated = usard::hal::sim::generateScenario(seed);
    const auto scenario = usard::hal::sim::loadScenarioText(generated.yaml, fmt::format("building {}", seed));
    if (!scenario) {
      std::cerr << "usar-eval: generated building " << seed << " is not valid: " << scenario.error().front().format()
                << '\n';
      return kExitDataError;
    }
    const auto world = usard::hal::sim::SimWorld::fromScenario(*scenario, std::chrono::hours(6));
    if (!world) {
      std::cerr << "usar-eval: building " << seed << ": " << world.error().message << '\n';
      return kExitDataError;
    }
    const usard::tools::SimulatedLogOptions o = usard::tools::buildingLogOptions(seed);
    const auto log = usard::tools::simulateCarmenLog(*world, o);
    const std::string name = fmt::format("building-{}", seed);
    const std::string comment =
        fmt::format("generated building {}: {} beams, a scan every {:.2f} m, range noise {:.3f} m", seed, o.beams,
                    o.step_m, o.range_noise_m);
    if (auto st = usard::tools::writeGzipFile(dir + "/" + name + "-seed1.log.gz",
                                              usard::tools::formatCarmenLog(log, comment));
        !st) {
      std::cerr << "usar-eval: " << st.error().message << '\n';
      return kExitIo;
    }
    std::ofstream(dir + "/" + name + ".ref.txt") << usard::tools::formatReference(log);
    std::ofstream(dir + "/" + name + ".yaml") << generated.yaml;
    std::cerr << fmt::format("{}: {:.0f} m x {:.0f} m, {} corridors, {} rooms, {} halls; {}\n", name,
                             generated.summary.width_m, generated.summary.depth_m, generated.summary.corridors,
                             generated.summary.rooms, generated.summary.halls, comment);
    names.push_back(name);
  }
  return runSuite(dir, out, cli, names, {1});
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluations of usard's world model."};
  app.require_subcommand(1);
  CLI::App* slam = app.add_subcommand("slam", "trajectory errors against a reference");
  std::string estimate, reference, suite, out;
  std::vector<std::string> logs{"intel", "aces", "freiburg-079"};
  std::vector<int> seeds{1, 2, 3, 4, 5};
  usard::tools::SlamCliOptions cli;
  auto* est_opt = slam->add_option("--estimate", estimate, "trajectory to evaluate (time x y yaw)");
  slam->add_option("--reference", reference, "reference trajectory")->needs(est_opt);
  est_opt->needs("--reference");
  auto* suite_opt = slam->add_option("--carmen-suite", suite, "directory of noisy-odometry CARMEN logs");
  suite_opt->excludes(est_opt);
  std::string buildings_text;
  auto* generated_opt = slam->add_option(
      "--generated-suite", buildings_text,
      "building seeds, a range or a list (2001-2020 is the evaluation set, 1001-1099 are for development): each "
      "building from usar-sim generate, recorded as a CARMEN log with noisy odometry as usar-sim carmen does");
  generated_opt->excludes(est_opt)->excludes(suite_opt);
  slam->add_option("--out", out, "write each run's trajectory and map under this directory");
  slam->add_option("--logs", logs, "logs of the suite")->needs(suite_opt)->delimiter(',');
  slam->add_option("--seeds", seeds, "seeds of the suite")->needs(suite_opt)->delimiter(',');
  usard::tools::addSlamOptions(*slam, cli);
  CLI::App* detect = app.add_subcommand("detect", "single-frame detection AP on a video with MOTChallenge boxes");
  usard::tools::DetectArgs d;
  detect->add_option("--video", d.video, "the video")->required();
  detect->add_option("--gt", d.ground_truth, "MOTChallenge gt.txt (frame k is the video's frame k)")->required();
  detect->add_option("--detector", d.detector, "OpenCV's built-in HOG people detector: default or daimler");
  detect->add_option("--engines", d.engines, "HOG engines to run: opencv, usard")->delimiter(',');
  detect->add_option("--detections", d.detections, "also score these detections (MOTChallenge det.txt)");
  detect->add_option("--frames", d.frames, "first N frames only (0: all)");
  detect->add_option("--threads", d.threads, "threads for our engine (OpenCV runs on one: see detect.cpp)")
      ->check(CLI::Range(1, 64));
  detect->add_option("--hit-threshold", d.hit_threshold, "SVM score a window needs");
  detect->add_option("--plot", d.plot, "write the precision-recall curves here (PNG)");
  CLI::App* faults = app.add_subcommand(
      "faults", "the fault matrix: every fault mode on the laser, the IMU and the wheels, one simulated mission each");
  usard::tools::FaultMatrixArgs f;
  f.usard = USARD_BIN;
  f.source_dir = USARD_SOURCE_DIR;
  faults->add_option("--usard", f.usard, "the usard binary to run")->capture_default_str();
  faults->add_option("--source", f.source_dir, "the checkout whose config/ and config/scenarios/ are used")
      ->capture_default_str();
  faults->add_option("--out", f.out, "keep every run (config, scenario, log, outputs) under this folder");
  faults->add_option("--scenarios", f.scenarios, "scenarios (config/scenarios/NAME.yaml)")
      ->delimiter(',')
      ->capture_default_str();
  faults->add_option("--devices", f.devices, "devices to fault")->delimiter(',')->capture_default_str();
  faults->add_option("--modes", f.modes, "fault modes")
      ->delimiter(',')
      ->check(CLI::IsMember({"off", "stuck", "garbage", "slow", "delayed", "intermittent"}))
      ->capture_default_str();
  faults->add_option("--at", f.fault_at_fraction, "the fault starts this fraction into the mission")
      ->check(CLI::Range(0.0, 0.9))
      ->capture_default_str();
  faults->add_option("--fault-duration", f.fault_duration_s, "seconds each fault lasts")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  faults->add_option("--seed", f.seed, "simulation seed")->capture_default_str();
  faults->add_flag("!--no-loop-closure-column", f.without_loop_closure,
                   "skip the second run of every cell with loop closure off");
  CLI::App* victims = app.add_subcommand(
      "victims", "a mission's victims.json (or hazmats.json) against truth.json: the paper's full-system rule");
  usard::tools::VictimEvalArgs v;
  victims->add_option("--estimate", v.estimate, "victims.json or hazmats.json of a mission")->required();
  victims->add_option("--truth", v.truth, "truth.json of the same mission")->required();
  victims->add_option("--plot", v.plot, "write the precision-recall curve here (PNG)");
  victims->add_option("--radius", v.radius_m, "an estimate this close (floor plane) finds an object [m]")
      ->check(CLI::Range(0.01, 100.0))
      ->capture_default_str();
  victims->add_option("--threshold", v.threshold, "the operating point: objects at this confidence and above")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  victims->add_flag("--json", v.json, "print the whole evaluation as JSON");
  CLI::App* missions = app.add_subcommand(
      "missions", "whole simulated missions: AP, recall and false positives by sensor and negative evidence");
  usard::tools::MissionsArgs m;
  m.usard = USARD_BIN;
  m.source_dir = USARD_SOURCE_DIR;
  missions->add_option("--usard", m.usard, "the usard binary to run")->capture_default_str();
  missions->add_option("--source", m.source_dir, "the checkout whose config/ and config/scenarios/ are used")
      ->capture_default_str();
  missions->add_option("--scenarios", m.scenarios, "scenarios (config/scenarios/NAME.yaml)")
      ->delimiter(',')
      ->capture_default_str();
  missions->add_option("--seeds", m.seeds, "simulation seeds (none was used to choose a setting)")
      ->delimiter(',')
      ->capture_default_str();
  missions->add_option("--jobs", m.jobs, "missions at once")->check(CLI::Range(1, 16))->capture_default_str();
  missions->add_option("--threshold", m.threshold, "the operating point: objects at this confidence and above")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  auto* missions_out = missions->add_option("--out", m.out, "keep every run (config, log, outputs) under this folder");
  missions->add_flag("--rescore", m.rescore, "score the runs already under --out again, without running them")
      ->needs(missions_out);
  CLI11_PARSE(app, argc, argv);
  if (missions->parsed()) return usard::tools::runMissions(m);
  if (victims->parsed()) return usard::tools::runVictimEval(v);
  if (detect->parsed()) return usard::tools::runDetect(d);
  if (faults->parsed()) return usard::tools::runFaultMatrix(f);
  if (!suite.empty()) return runSuite(suite, out, cli, logs, seeds);
  if (!buildings_text.empty()) {
    const auto buildings = parseSeedList(buildings_text);
    if (!buildings) {
      std::cerr << "usar-eval slam: --generated-suite '" << buildings_text
                << "': give seeds as a range (2001-2020) or a list (1001,1005)\n";
      return usard::tools::kExitUsage;
    }
    return runGeneratedSuite(out, cli, *buildings);
  }
  if (estimate.empty()) {
    std::cerr << "usar-eval slam: give --estimate and --reference, or --carmen-suite\n";
    return 64;
  }
  return evaluateFiles(estimate, reference);
}
