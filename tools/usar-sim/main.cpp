// usar-sim: the simulator's offline tools.
//   usar-sim render    dumps visual and thermal frames with per-frame
//                      annotations, contact sheets and the scenario's truth.json.
//   usar-sim generate  writes a random, valid building as a scenario file.
//   usar-sim carmen    records a CARMEN log with noisy odometry (and its
//                      reference) of a scenario's robot path.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

#include "usard/hal/sim/camera_models.hpp"
#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/scenario_generator.hpp"
#include "usard/hal/sim/sim_backends.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/hal/sim/truth.hpp"
#include "usard/tools/progress_bar.hpp"
#include "usard/tools/simulated_log.hpp"

namespace sim = usard::hal::sim;
using nlohmann::json;
using usard::Duration;
using usard::TimePoint;

namespace {

constexpr int kExitUsage = 64;
constexpr int kExitDataError = 65;
constexpr int kExitConfig = 78;
constexpr int kExitIo = 74;

struct Options {
  std::string scenario;
  std::string robot;  // a robot description file; empty: the built-in one
  std::uint64_t seed{42};
  std::string visual_id{"camera0"};
  std::string thermal_id{"thermal0"};
  int width{640};
  int height{480};
  int thermal_width{160};
  int thermal_height{120};
  double rate_hz{15.0};
  double duration_s{0};  // 0: until the robot has finished its path
  int every{15};
  std::vector<double> at_s;
  std::string out{"usar-sim-out"};
  int sheet_frames{12};
  bool no_frames{false};
};

/// A frame's box of one object: [x, y, w, h] in pixels, from a mask.
struct PixelBox {
  int x0{1 << 30}, y0{1 << 30}, x1{-1}, y1{-1};
  long count{0};
  void add(int x, int y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
    ++count;
  }
  bool empty() const { return count == 0; }
  json toJson(int scale) const {
    return json::array({x0 / scale, y0 / scale, (x1 - x0 + 1) / scale, (y1 - y0 + 1) / scale});
  }
  cv::Rect rect(int scale) const { return {x0 / scale, y0 / scale, (x1 - x0 + 1) / scale, (y1 - y0 + 1) / scale}; }
};

struct ObjectView {
  std::size_t object;
  PixelBox full, visible, upper;
};

/// Boxes of the annotated objects in one camera: what shows (from the full
/// render) and the whole object (rendered alone), so occlusion is measured,
/// not guessed.
std::vector<ObjectView> annotate(const sim::Scene& scene, sim::SceneRenderer& main, sim::SceneRenderer& alone,
                                 const sim::CameraPose& pose, std::vector<std::uint16_t>& ids,
                                 std::vector<std::uint8_t>& upper) {
  std::vector<ObjectView> views;
  main.objectBuffer(scene, ids);
  const auto& k = main.renderIntrinsics();
  const auto& objects = scene.objects();
  for (std::size_t o = 1; o < objects.size(); ++o) {
    const auto kind = objects[o].kind;
    if (kind == sim::ObjectKind::kHeatSource) continue;
    const Eigen::Vector3f rel =
        pose.world_from_camera.transpose() * (objects[o].position.cast<float>() - pose.position);
    if (rel.z() < 0.1F || rel.norm() > 20.0F) continue;
    alone.rasterize(scene, pose, static_cast<int>(o));
    ObjectView v{o, {}, {}, {}};
    const auto& prim = alone.primitives();
    alone.upperBodyBuffer(scene, upper);
    for (int y = 0; y < k.height; ++y) {
      for (int x = 0; x < k.width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y * k.width + x);
        if (prim[i] == sim::SceneRenderer::kNoPrimitive) continue;
        v.full.add(x, y);
        if (upper[i] != 0) v.upper.add(x, y);
        if (ids[i] == o) v.visible.add(x, y);
      }
    }
    if (!v.full.empty()) views.push_back(v);
  }
  return views;
}

json viewsJson(const sim::Scene& scene, const std::vector<ObjectView>& views, const sim::CameraPose& pose, int scale) {
  json list = json::array();
  for (const auto& v : views) {
    const auto& obj = scene.objects()[v.object];
    const Eigen::Vector3f rel = pose.world_from_camera.transpose() * (obj.position.cast<float>() - pose.position);
    const double visibility = static_cast<double>(v.visible.count) / static_cast<double>(v.full.count);
    json j = {{"id", obj.id},
              {"kind", sim::objectKindName(obj.kind)},
              {"class", obj.label},
              {"distance_m", std::round(rel.norm() * 1000.0) / 1000.0},
              {"bearing_rad", std::round(std::atan2(-rel.x(), rel.z()) * 1e4) / 1e4},
              {"box_full", v.full.toJson(scale)},
              {"visibility", std::round(visibility * 1000.0) / 1000.0},
              {"occlusion", std::round((1.0 - visibility) * 1000.0) / 1000.0}};
    j["box_visible"] = v.visible.empty() ? json(nullptr) : v.visible.toJson(scale);
    if (!v.upper.empty()) j["box_upper_body"] = v.upper.toJson(scale);
    list.push_back(std::move(j));
  }
  return list;
}

cv::Scalar boxColour(sim::ObjectKind kind) {
  switch (kind) {
    case sim::ObjectKind::kVictim: return {60, 220, 60};
    case sim::ObjectKind::kHazmatSign: return {0, 140, 255};
    default: return {255, 0, 255};  // decoys
  }
}

cv::Mat thermalFalseColour(const cv::Mat& ck) {
  cv::Mat celsius;
  ck.convertTo(celsius, CV_32F, 0.01, -273.15);
  cv::Mat scaled;
  celsius.convertTo(scaled, CV_8U, 255.0 / 25.0, -15.0 * 255.0 / 25.0);  // 15..40 °C
  cv::Mat colour;
  cv::applyColorMap(scaled, colour, cv::COLORMAP_INFERNO);
  return colour;
}

void drawViews(cv::Mat& img, const sim::Scene& scene, const std::vector<ObjectView>& views, double scale) {
  for (const auto& v : views) {
    const auto& obj = scene.objects()[v.object];
    if (v.visible.empty()) continue;
    auto r = v.full.rect(1);
    cv::Rect box(static_cast<int>(r.x * scale), static_cast<int>(r.y * scale), static_cast<int>(r.width * scale),
                 static_cast<int>(r.height * scale));
    cv::rectangle(img, box, boxColour(obj.kind), 1);
    if (!v.upper.empty() && obj.kind == sim::ObjectKind::kVictim) {
      auto u = v.upper.rect(1);
      cv::rectangle(img,
                    cv::Rect(static_cast<int>(u.x * scale), static_cast<int>(u.y * scale),
                             static_cast<int>(u.width * scale), static_cast<int>(u.height * scale)),
                    {255, 255, 0}, 1);
    }
    const double vis = static_cast<double>(v.visible.count) / static_cast<double>(v.full.count);
    const std::string label =
        obj.kind == sim::ObjectKind::kHazmatSign ? obj.label : fmt::format("{} {:.0f}%", obj.id, vis * 100);
    cv::putText(img, label, {box.x, std::max(8, box.y - 2)}, cv::FONT_HERSHEY_PLAIN, 0.7, boxColour(obj.kind), 1);
  }
}

cv::Mat contactSheet(const std::vector<cv::Mat>& tiles, const std::vector<std::string>& captions) {
  if (tiles.empty()) return {};
  const int cols = std::min<int>(4, static_cast<int>(tiles.size()));
  const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
  const int tw = tiles[0].cols, th = tiles[0].rows;
  cv::Mat sheet(rows * (th + 4) + 4, cols * (tw + 4) + 4, CV_8UC3, cv::Scalar(30, 30, 30));
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    cv::Mat roi = sheet(cv::Rect(4 + c * (tw + 4), 4 + r * (th + 4), tw, th));
    tiles[i].copyTo(roi);
    cv::putText(roi, captions[i], {4, th - 6}, cv::FONT_HERSHEY_PLAIN, 0.9, {255, 255, 255}, 1);
  }
  return sheet;
}

int render(const Options& opt) {
  auto scenario = sim::loadScenarioFile(opt.scenario);
  if (!scenario) {
    for (const auto& issue : scenario.error()) std::cerr << issue.format() << "\n";
    return kExitConfig;
  }
  const Duration horizon =
      opt.duration_s > 0 ? usard::durationFromSeconds(opt.duration_s) : Duration(std::chrono::hours(1));
  usard::hal::RobotDescription robot = usard::hal::RobotDescription::builtIn();
  if (!opt.robot.empty()) {
    auto loaded = usard::hal::loadRobotDescription(opt.robot);
    if (!loaded) {
      for (const auto& issue : loaded.error()) std::cerr << issue.format() << "\n";
      return kExitConfig;
    }
    robot = std::move(*loaded);
  }
  auto world = sim::SimWorld::fromScenario(*scenario, horizon, robot);
  if (!world) {
    std::cerr << "usar-sim: " << world.error().message << "\n";
    return kExitConfig;
  }
  const double duration =
      opt.duration_s > 0 ? opt.duration_s : usard::toSeconds(world->motion().back().time.time_since_epoch());
  std::vector<TimePoint> times;
  if (!opt.at_s.empty()) {
    for (double t : opt.at_s) times.push_back(TimePoint{} + usard::durationFromSeconds(t));
  } else {
    const auto frames = static_cast<std::int64_t>(std::floor(duration * opt.rate_hz));
    for (std::int64_t k = 0; k <= frames; k += opt.every) {
      times.push_back(TimePoint{} + usard::durationFromSeconds(static_cast<double>(k) / opt.rate_hz));
    }
  }

  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(opt.out) / "visual", ec);
  fs::create_directories(fs::path(opt.out) / "thermal", ec);
  if (ec) {
    std::cerr << "usar-sim: cannot create " << opt.out << ": " << ec.message() << "\n";
    return kExitIo;
  }
  const sim::SensorMount& vm = world->sensors().visual_camera;
  const sim::SensorMount& tm = world->sensors().thermal_camera;
  // The robot's cameras, scaled to the sizes asked for.
  const auto vk = sim::CameraIntrinsics::fromModel(robot.visual_camera.model, opt.width, opt.height);
  const auto tk = sim::CameraIntrinsics::fromModel(robot.thermal_camera.model, opt.thermal_width, opt.thermal_height);
  sim::SceneRenderer visual(vk), visual_alone(vk);
  sim::SceneRenderer thermal(tk, sim::kThermalSupersample), thermal_alone(tk, sim::kThermalSupersample);
  const std::uint64_t visual_seed = sim::deviceSeed(opt.seed, opt.visual_id + "/pixels");
  const std::uint64_t thermal_seed = sim::deviceSeed(opt.seed, opt.thermal_id + "/pixels");
  const auto columns = sim::thermalColumnOffsets(sim::deviceSeed(opt.seed, opt.thermal_id + "/columns"), tk.width);
  // As the daemon's sim backend: the scenario's noise, else the device default.
  const double thermal_noise_c =
      world->noise().thermal_celsius.value_or(usard::hal::ThermalCameraOptions{}.noise_celsius);

  std::ofstream annotations(fs::path(opt.out) / "annotations.jsonl");
  cv::Mat rgb(vk.height, vk.width, CV_8UC3), ck(tk.height, tk.width, CV_16UC1);
  std::vector<std::uint16_t> ids;
  std::vector<std::uint8_t> upper;
  std::vector<cv::Mat> visual_tiles, thermal_tiles;
  std::vector<std::string> captions;
  // Spread the sheet's frames over the whole run.
  const auto sheet_frames = static_cast<std::size_t>(std::max(1, opt.sheet_frames));
  const std::size_t sheet_stride = std::max<std::size_t>(1, (times.size() + sheet_frames - 1) / sheet_frames);
  usard::tools::ProgressBar progress(times.size(), "frames");
  for (std::size_t f = 0; f < times.size(); ++f) {
    const TimePoint t = times[f];
    const auto index = static_cast<std::uint64_t>(std::llround(usard::toSeconds(t.time_since_epoch()) * opt.rate_hz));
    const sim::VisualFrame vf = sim::renderVisualFrame(*world, visual, t, visual_seed, rgb.data, rgb.step);
    sim::renderThermalFrame(*world, thermal, t, thermal_seed, thermal_noise_c, columns,
                            reinterpret_cast<std::uint16_t*>(ck.data), ck.step / 2);
    const sim::CameraPose vpose = sim::cameraPoseAt(*world, t, vm);
    const sim::CameraPose tpose = sim::cameraPoseAt(*world, sim::thermalImageTime(t), tm);
    const auto vviews = annotate(world->scene(), visual, visual_alone, vpose, ids, upper);
    const auto tviews = annotate(world->scene(), thermal, thermal_alone, tpose, ids, upper);

    const std::string name = fmt::format("{:06d}", index);
    cv::Mat bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    if (!opt.no_frames) {
      if (!cv::imwrite((fs::path(opt.out) / "visual" / (name + ".png")).string(), bgr) ||
          !cv::imwrite((fs::path(opt.out) / "thermal" / (name + ".png")).string(), ck)) {
        std::cerr << "\nusar-sim: cannot write frames to " << opt.out << "\n";
        return kExitIo;
      }
    }
    const sim::RobotMotion m = world->robotAt(t);
    json line = {{"frame", index},
                 {"time_s", usard::toSeconds(t.time_since_epoch())},
                 {"visual", opt.no_frames ? json(nullptr) : json("visual/" + name + ".png")},
                 {"thermal", opt.no_frames ? json(nullptr) : json("thermal/" + name + ".png")},
                 {"robot_world", {m.pose.x, m.pose.y, m.pose.yaw}},
                 {"exposure_s", vf.exposure_s},
                 {"motion_blur_px", vf.blur_px},
                 {"visual_objects", viewsJson(world->scene(), vviews, vpose, 1)},
                 {"thermal_objects", viewsJson(world->scene(), tviews, tpose, sim::kThermalSupersample)}};
    annotations << line.dump() << "\n";

    if (f % sheet_stride == 0 && visual_tiles.size() < static_cast<std::size_t>(opt.sheet_frames)) {
      cv::Mat tile;
      cv::resize(bgr, tile, {320, 240}, 0, 0, cv::INTER_AREA);
      drawViews(tile, world->scene(), vviews, 320.0 / vk.width);
      visual_tiles.push_back(tile);
      cv::Mat ttile;
      cv::resize(thermalFalseColour(ck), ttile, {320, 240}, 0, 0, cv::INTER_NEAREST);
      drawViews(ttile, world->scene(), tviews, 320.0 / (tk.width * sim::kThermalSupersample));
      thermal_tiles.push_back(ttile);
      captions.push_back(fmt::format("t={:.1f}s", usard::toSeconds(t.time_since_epoch())));
    }
    progress.update(f + 1);
  }
  if (!annotations) {
    std::cerr << "usar-sim: cannot write annotations to " << opt.out << "\n";
    return kExitIo;
  }
  // JPEG: a sheet is for looking at, and noisy frames compress poorly as PNG.
  const std::vector<int> jpeg{cv::IMWRITE_JPEG_QUALITY, 90};
  cv::imwrite((fs::path(opt.out) / "contact_visual.jpg").string(), contactSheet(visual_tiles, captions), jpeg);
  cv::imwrite((fs::path(opt.out) / "contact_thermal.jpg").string(), contactSheet(thermal_tiles, captions), jpeg);
  const sim::TruthCameras cams{vk, tk};
  std::ofstream(fs::path(opt.out) / "truth.json")
      << sim::truthDocument(*world, cams, usard::durationFromSeconds(duration)).dump(1) << "\n";
  std::cerr << fmt::format("usar-sim: {} frames, annotations and contact sheets in {}\n", times.size(), opt.out);
  return 0;
}

/// How a detector trained on real people (OpenCV's default HOG people
/// detector, Dalal-Triggs) does on rendered frames: recall on standing
/// victims tall enough for its 64x128 window, false positives per frame, and
/// hits on the visual decoys. A check that rendered people look like people,
/// not a measure of our own detector.
int hogCheck(const std::string& folder, double min_visibility) {
  namespace fs = std::filesystem;
  std::ifstream in(fs::path(folder) / "annotations.jsonl");
  if (!in) {
    std::cerr << "usar-sim: no annotations.jsonl in " << folder << " (run usar-sim render first)\n";
    return kExitIo;
  }
  cv::HOGDescriptor hog;
  hog.setSVMDetector(cv::HOGDescriptor::getDefaultPeopleDetector());
  double frames = 0, people = 0, found = 0, false_positives = 0, decoy_hits = 0, decoys = 0;
  auto iou = [](const cv::Rect& a, const cv::Rect& b) {
    const double inter = (a & b).area();
    return inter / (a.area() + b.area() - inter);
  };
  std::string line;
  while (std::getline(in, line)) {
    const json a = json::parse(line, nullptr, false);
    if (a.is_discarded() || a.value("visual", json()).is_null()) continue;
    const cv::Mat img = cv::imread((fs::path(folder) / a.at("visual").get<std::string>()).string());
    if (img.empty()) continue;
    ++frames;
    std::vector<cv::Rect> boxes;
    std::vector<double> weights;
    hog.detectMultiScale(img, boxes, weights, 0.0, {8, 8}, {0, 0}, 1.05, 2.0);
    for (auto& b : boxes) {  // to the person inside the window, as OpenCV's peopledetect sample does
      b.x += static_cast<int>(0.1 * b.width);
      b.width = static_cast<int>(0.8 * b.width);
      b.y += static_cast<int>(0.07 * b.height);
      b.height = static_cast<int>(0.8 * b.height);
    }
    std::vector<bool> used(boxes.size(), false);
    for (const auto& o : a.at("visual_objects")) {
      if (o.at("box_visible").is_null()) continue;
      const auto& f = o.at("box_full");
      const cv::Rect truth(f[0].get<int>(), f[1].get<int>(), f[2].get<int>(), f[3].get<int>());
      const std::string kind = o.at("kind");
      const bool person = kind == "victim" && o.at("class") == "standing";
      const bool decoy = kind == "poster" || kind == "mannequin";
      if (!person && !decoy) continue;
      if (truth.height < 96 || o.at("visibility").get<double>() < min_visibility) continue;
      bool hit = false;
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        if (!used[i] && iou(boxes[i], truth) >= 0.5) {
          used[i] = true;
          hit = true;
          break;
        }
      }
      if (person) {
        ++people;
        found += hit ? 1 : 0;
      } else {
        ++decoys;
        decoy_hits += hit ? 1 : 0;
      }
    }
    for (const bool u : used) false_positives += u ? 0 : 1;
  }
  std::cout << fmt::format(
      "frames {}\nstanding victims (>= 96 px tall, visibility >= {:.2f}): {}\nfound by OpenCV's default HOG "
      "people detector: {} ({:.1f}%)\nfalse positives: {} ({:.2f} per frame)\nvisual decoys in view: {}, "
      "detected as people: {}\n",
      frames, min_visibility, people, found, people > 0 ? 100.0 * found / people : 0.0, false_positives,
      frames > 0 ? static_cast<double>(false_positives) / frames : 0.0, decoys, decoy_hits);
  return 0;
}

int generate(std::uint64_t seed, const std::string& out) {
  const sim::GeneratedScenario g = sim::generateScenario(seed);
  // The generator's own check: a file the validator refuses is a bug here.
  if (const auto sc = sim::loadScenarioText(g.yaml, out); !sc) {
    for (const auto& issue : sc.error()) std::cerr << "usar-sim: generated: " << issue.format() << '\n';
    return kExitDataError;
  }
  std::ofstream f(out);
  f << g.yaml;
  f.flush();
  if (!f) {
    std::cerr << "usar-sim: " << out << ": cannot write\n";
    return kExitIo;
  }
  const auto& m = g.summary;
  std::cout << fmt::format(
      "{}: {:.1f} m x {:.1f} m, {} corridors, {} rooms, {} halls, {} doors, {} victims ({} partly hidden), "
      "{} mannequins, {} posters, {} heat sources, {} hazmat signs, a path of {:.0f} m\n",
      out, m.width_m, m.depth_m, m.corridors, m.rooms, m.halls, m.doors, m.victims, m.hidden_victims, m.mannequins,
      m.posters, m.heat_sources, m.hazmat_signs, m.path_length_m);
  return 0;
}

int carmen(const std::string& scenario_file, const std::string& robot_file, const usard::tools::SimulatedLogOptions& o,
           const std::string& out, const std::string& ref) {
  const auto scenario = sim::loadScenarioFile(scenario_file);
  if (!scenario) {
    for (const auto& issue : scenario.error()) std::cerr << "usar-sim: " << issue.format() << '\n';
    return kExitConfig;
  }
  auto robot = usard::hal::RobotDescription::builtIn();
  if (!robot_file.empty()) {
    auto loaded = usard::hal::loadRobotDescription(robot_file);
    if (!loaded) {
      for (const auto& issue : loaded.error()) std::cerr << "usar-sim: " << issue.format() << '\n';
      return kExitConfig;
    }
    robot = std::move(*loaded);
  }
  const auto world = sim::SimWorld::fromScenario(*scenario, std::chrono::hours(6), robot);
  if (!world) {
    std::cerr << "usar-sim: " << world.error().message << '\n';
    return kExitDataError;
  }
  const usard::tools::SimulatedLog log = usard::tools::simulateCarmenLog(*world, o);
  const std::string comment = fmt::format(
      "usar-sim carmen --scenario {} --seed {}: {} beams, a scan every {:.2f} m or {:.2f} rad, odometry {}",
      scenario_file, o.seed, o.beams, o.step_m, o.step_rad,
      o.noisy_odometry
          ? "with the noisy-odometry recipe (sigma_xy=0.10*|dt|+0.01 m, sigma_th=0.10*|dth|+0.02*|dt|+0.005 rad)"
          : "exact (the truth)");
  const std::string ref_path = ref.empty() ? out + ".ref.txt" : ref;
  std::ofstream lf(out), rf(ref_path);
  lf << usard::tools::formatCarmenLog(log, comment);
  rf << usard::tools::formatReference(log);
  lf.flush();
  rf.flush();
  if (!lf || !rf) {
    std::cerr << "usar-sim: " << out << " or " << ref_path << ": cannot write\n";
    return kExitIo;
  }
  std::cout << fmt::format("{}: {} scans; reference {}\n", out, log.log.scans.size(), ref_path);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "usar-sim: render frames and annotations from a simulator scenario, generate buildings, record CARMEN logs"};
  app.require_subcommand(1);
  Options opt;
  auto* cmd = app.add_subcommand("render", "dump visual and thermal frames with per-frame annotations");
  cmd->add_option("--scenario", opt.scenario, "scenario file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--robot", opt.robot,
                  "robot description file: the sensors' mounts and camera models (default: the built-in one, "
                  "config/robot-description.yaml as shipped)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--seed", opt.seed, "the run's seed (the daemon's simulation.seed)")->capture_default_str();
  cmd->add_option("--every", opt.every, "dump every N-th visual frame")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--at", opt.at_s, "dump the frames at these times [s] instead")->delimiter(',');
  cmd->add_option("--duration", opt.duration_s, "seconds to cover (default: the robot's whole path)");
  cmd->add_option("--rate", opt.rate_hz, "visual frame rate [Hz]")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--width", opt.width, "visual width")->capture_default_str()->check(CLI::Range(16, 4096));
  cmd->add_option("--height", opt.height, "visual height")->capture_default_str()->check(CLI::Range(16, 4096));
  cmd->add_option("--out", opt.out, "output folder")->capture_default_str();
  cmd->add_option("--sheet-frames", opt.sheet_frames, "frames on each contact sheet")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_flag("--no-frames", opt.no_frames, "write annotations and contact sheets only");
  std::string check_folder;
  double min_visibility = 0.7;
  auto* check = app.add_subcommand("hog-check", "run OpenCV's default HOG people detector over rendered frames");
  check->add_option("folder", check_folder, "a folder written by usar-sim render")->required();
  check->add_option("--min-visibility", min_visibility, "count people at least this visible")->capture_default_str();
  std::uint64_t generate_seed = 1;
  std::string generate_out;
  auto* gen = app.add_subcommand("generate", "write a random, valid building as a scenario file");
  gen->add_option("--seed", generate_seed, "the building's seed")->required();
  gen->add_option("--out", generate_out, "scenario file to write")->required();
  usard::tools::SimulatedLogOptions log_options;
  std::string carmen_scenario, carmen_robot, carmen_out, carmen_ref;
  auto* car = app.add_subcommand("carmen", "record a CARMEN log with noisy odometry of a scenario's robot path");
  car->add_option("--scenario", carmen_scenario, "scenario file")->required()->check(CLI::ExistingFile);
  car->add_option("--robot", carmen_robot, "robot description file (default: the built-in one)")
      ->check(CLI::ExistingFile);
  car->add_option("--out", carmen_out, "CARMEN log to write")->required();
  car->add_option("--ref", carmen_ref, "reference trajectory to write (default: OUT.ref.txt)");
  car->add_option("--seed", log_options.seed, "the noise's seed")->capture_default_str();
  car->add_option("--beams", log_options.beams, "beams over 180 degrees")
      ->capture_default_str()
      ->check(CLI::Range(2, 10000));
  car->add_option("--step", log_options.step_m, "a scan after this much travel [m]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  car->add_option("--step-angle", log_options.step_rad, "or this much turning [rad]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 3.2));
  car->add_option("--max-range", log_options.max_range_m, "no return beyond [m]")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 80.0));
  car->add_option("--range-noise", log_options.range_noise_m, "range noise sigma [m]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  bool exact_odometry = false;
  car->add_flag("--exact-odometry", exact_odometry,
                "odometry equal to the truth (a corrected log, for ../shared/tools/make-noisy-carmen.py)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }
  try {
    if (check->parsed()) return hogCheck(check_folder, min_visibility);
    if (gen->parsed()) return generate(generate_seed, generate_out);
    if (car->parsed()) {
      log_options.noisy_odometry = !exact_odometry;
      return carmen(carmen_scenario, carmen_robot, log_options, carmen_out, carmen_ref);
    }
    return render(opt);
  } catch (const std::exception& e) {
    std::cerr << "usar-sim: " << e.what() << "\n";
    return kExitDataError;
  }
}
