#include "usard/hal/robot_description.hpp"

#include <cmath>
#include <filesystem>
#include <numbers>

#include <fmt/format.h>

#include "usard/core/worldmodel/camera_calibration.hpp"

namespace usard::hal {
namespace {

using schema::Range;
using schema::Section;

constexpr double kDeg = std::numbers::pi / 180.0;

/// position: [x, y, z] and yaw_deg, pitch_deg, roll_deg into `mount`
/// (absent keys keep its values).
void readMount(Section& s, worldmodel::SensorMount& mount, bool position_required) {
  double xyz[3] = {mount.x_m, mount.y_m, mount.z_m};
  if (s.numbers("position", xyz, 3, {-5, 5, "m"}, position_required)) {
    mount.x_m = xyz[0];
    mount.y_m = xyz[1];
    mount.z_m = xyz[2];
  }
  const auto angle = [&s](const char* key, double& rad, Range range) {
    double deg = rad / kDeg;
    s.number(key, deg, range);
    rad = deg * kDeg;
  };
  angle("yaw_deg", mount.yaw_rad, {-180, 180, "deg"});
  angle("pitch_deg", mount.pitch_rad, {-90, 90, "deg (positive looks down)"});
  angle("roll_deg", mount.roll_rad, {-180, 180, "deg"});
}

/// A relative calibration path is taken from the description's folder.
std::string resolveBeside(const std::string& description_file, const std::string& name) {
  const std::filesystem::path p(name);
  if (p.is_absolute() || description_file.empty()) return name;
  return (std::filesystem::path(description_file).parent_path() / p).string();
}

void readCamera(schema::Context& ctx, Section& top, const char* name, CameraDescription& camera,
                const std::string& file) {
  Section s = top.child(name, true);
  readMount(s, camera.mount, true);
  const bool has_model = s.has("model");
  const bool has_calibration = s.has("calibration");
  if (has_model == has_calibration && s.present()) {
    ctx.report(s.mark(), s.path(),
               has_model ? "give either model (an ideal camera) or calibration (a calibrated one), not both"
                         : "missing its model: model: {width, height, hfov_deg} or calibration: FILE");
  }
  std::string calibration;
  s.string("calibration", calibration);
  Section model = s.child("model");
  if (model.present()) {
    int width = camera.model.width;
    int height = camera.model.height;
    double hfov_deg = camera.hfov_rad / kDeg;
    model.integer("width", width, {16, 8192, "px"}, true);
    model.integer("height", height, {16, 8192, "px"}, true);
    model.number("hfov_deg", hfov_deg, {10, 170, "deg"}, true);
    camera.hfov_rad = hfov_deg * kDeg;
    camera.model = worldmodel::CameraModel::fromHorizontalFov(width, height, camera.hfov_rad);
    camera.calibration_file.clear();
  }
  model.finish();
  if (!calibration.empty()) {
    const std::string path = resolveBeside(file, calibration);
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {  // not a device or a fifo: it would never end
      ctx.report(s.markOf("calibration"), s.path() + ".calibration",
                 fmt::format("no calibration file at '{}'{}", path,
                             std::filesystem::path(calibration).is_relative()
                                 ? " (a relative path is taken from the robot description's folder)"
                                 : ""));
      s.finish();
      return;
    }
    auto loaded = worldmodel::loadCameraCalibration(path);
    if (loaded) {
      camera.model = *loaded;
      camera.calibration_file = path;
      camera.hfov_rad = 0.0;
    } else {
      // The calibration file's own problems, and the key that named it.
      ctx.report(s.markOf("calibration"), s.path() + ".calibration",
                 fmt::format("the calibration file '{}' is not usable ({} problem{}, below)", path,
                             loaded.error().size(), loaded.error().size() == 1 ? "" : "s"));
      for (auto& issue : loaded.error()) ctx.issues.push_back(std::move(issue));
    }
  }
  s.finish();
}

}  // namespace

RobotDescription RobotDescription::builtIn() {
  RobotDescription d;
  d.laser = {0.2, 0.0, 0.18, 0.0, 0.0, 0.0};
  d.visual_camera.mount = {0.15, 0.0, 0.62, 0.0, 5.0 * kDeg, 0.0};
  d.visual_camera.hfov_rad = 65.0 * kDeg;
  d.visual_camera.model = worldmodel::CameraModel::fromHorizontalFov(640, 480, d.visual_camera.hfov_rad);
  d.thermal_camera.mount = {0.15, 0.06, 0.56, 0.0, 5.0 * kDeg, 0.0};
  d.thermal_camera.hfov_rad = 57.0 * kDeg;  // a FLIR Lepton 3.5
  d.thermal_camera.model = worldmodel::CameraModel::fromHorizontalFov(160, 120, d.thermal_camera.hfov_rad);
  return d;
}

RobotDescriptionResult parseRobotDescription(std::string_view text, const std::string& file) {
  RobotDescription d = RobotDescription::builtIn();
  d.source_file = file;
  auto issues = schema::parseDocument(std::string(text), file, [&](const YAML::Node& root, schema::Context& ctx) {
    if (!root.IsMap()) {
      ctx.report(YAML::Mark(), "", root.IsDefined() && !root.IsNull() ? "expected a mapping" : "the file is empty");
      return;
    }
    Section top(ctx, root, "", root.Mark());
    int version = 0;
    top.integer("version", version, {1, 1000, ""}, true);
    if (version != 0 && version != kRobotDescriptionVersion) {
      ctx.report(root["version"], "version",
                 fmt::format("unsupported robot description version {}; this build reads version {}", version,
                             kRobotDescriptionVersion));
    }
    Section laser = top.child("laser", true);
    readMount(laser, d.laser, true);
    if (d.laser.pitch_rad != 0.0 || d.laser.roll_rad != 0.0) {
      ctx.report(laser.mark(), laser.path(),
                 "a tilted laser is not modelled: its scan plane must be horizontal (pitch_deg and roll_deg 0)");
    }
    laser.finish();
    readCamera(ctx, top, "visual_camera", d.visual_camera, file);
    readCamera(ctx, top, "thermal_camera", d.thermal_camera, file);
    top.finish();
  });
  if (!issues.empty()) return tl::unexpected(std::move(issues));
  return d;
}

RobotDescriptionResult loadRobotDescription(const std::string& path) {
  std::string text;
  std::vector<schema::Issue> issues;
  if (!schema::readTextFile(path, "robot description", text, issues)) return tl::unexpected(std::move(issues));
  return parseRobotDescription(text, path);
}

}  // namespace usard::hal
