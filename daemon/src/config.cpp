#include "usard/daemon/config.hpp"
#include "usard/daemon/map_export.hpp"

#include <cmath>
#include <filesystem>
#include <limits>
#include <set>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "usard/core/yaml_schema.hpp"

#include "usard/drivers/driver_backends.hpp"

namespace usard::daemon {
namespace {

using schema::Context;
using schema::describe;
using schema::join;
using schema::Range;
using schema::Section;

void readCommonDevice(Section& s, hal::DeviceOptions& d, const std::vector<std::string_view>& backends, Range rate,
                      Range queue, Context& ctx) {
  s.string("backend", d.backend, backends, true);
  s.string("id", d.id, {}, true);
  s.string("endpoint", d.endpoint);
  s.number("rate_hz", d.rate_hz, rate, true);
  s.integer("queue", d.queue_capacity, queue);
  s.boolean("required", d.required);
  if (d.id.size() > hal::DeviceId::kMaxLength) {
    ctx.report(s.mark(), s.path() + ".id", fmt::format("longer than {} characters", hal::DeviceId::kMaxLength));
  }
  if (!d.backend.empty()) {
    const bool hardware = drivers::isHardwareBackend(d.backend);
    const bool replay = d.backend == "replay";
    if (hardware && d.endpoint.empty()) {
      ctx.report(s.mark(), s.path() + ".endpoint",
                 fmt::format("backend '{}' needs an endpoint (device path, host:port or CAN interface)", d.backend));
    }
    if (replay && d.endpoint.empty()) {
      ctx.report(s.mark(), s.path() + ".endpoint", "backend 'replay' needs an endpoint: the recording (a ROS1 bag)");
    }
    if (!hardware && !replay && !d.endpoint.empty()) {
      ctx.report(s.mark(), s.path() + ".endpoint", fmt::format("backend '{}' takes no endpoint", d.backend));
    }
  }
  if (s.has("replay")) {
    Section replay = s.child("replay", false);
    replay.string("topic", d.replay.topic);
    replay.finish();
  }
}

void readDevices(Section& devices, DaemonConfig& c, Context& ctx) {
  const auto& names = drivers::knownBackendNames();
  {
    Section s = devices.child("laser", true);
    readCommonDevice(s, c.laser, names.laser, {1, 100, "Hz"}, {1, 1024, "scans"}, ctx);
    s.integer("beams", c.laser.beams, {2, static_cast<double>(hal::LaserScan::kMaxBeams), "beams"});
    s.number("fov_deg", c.laser.fov_deg, {1, 360, "deg"});
    s.number("range_min_m", c.laser.range_min_m, {0, 10, "m"});
    s.number("range_max_m", c.laser.range_max_m, {0.5, 100, "m"});
    s.number("range_noise_m", c.laser.range_noise_m, {0, 1, "m"});
    if (c.laser.range_min_m >= c.laser.range_max_m) {
      ctx.report(s.mark(), s.path() + ".range_min_m", "must be below range_max_m");
    }
    if (s.has("scip")) {
      Section scip = s.child("scip", false);
      hal::LaserOptions::Scip& o = c.laser.scip;
      scip.string("measurement", o.measurement, {"MD", "ME", "MS"});
      scip.integer("first_step", o.first_step, {-1, 1440, "step (-1: AMIN)"});
      scip.integer("last_step", o.last_step, {-1, 1440, "step (-1: AMAX)"});
      scip.integer("cluster", o.cluster, {1, 99, "steps"});
      scip.integer("interval", o.interval, {0, 9, "scans"});
      scip.integer("time_sync_round_trips", o.time_sync_round_trips, {0, 100, "round trips"});
      scip.boolean("reset_on_start", o.reset_on_start);
      scip.integer("baud", o.baud, {9600, 921600, "bit/s"});
      if (o.first_step >= 0 && o.last_step >= 0 && o.first_step > o.last_step) {
        ctx.report(scip.mark(), scip.path() + ".first_step", "must not exceed last_step");
      }
      scip.finish();
    }
    s.finish();
  }
  {
    Section s = devices.child("visual_camera", true);
    readCommonDevice(s, c.visual_camera, names.visual_camera, {0.5, 120, "Hz"}, {1, 16, "frames"}, ctx);
    s.integer("width", c.visual_camera.width, {16, 4096, "px"});
    s.integer("height", c.visual_camera.height, {16, 4096, "px"});
    s.finish();
  }
  {
    Section s = devices.child("thermal_camera", true);
    readCommonDevice(s, c.thermal_camera, names.thermal_camera, {0.5, 60, "Hz"}, {1, 16, "frames"}, ctx);
    s.integer("width", c.thermal_camera.width, {16, 1024, "px"});
    s.integer("height", c.thermal_camera.height, {16, 1024, "px"});
    s.number("noise_celsius", c.thermal_camera.noise_celsius, {0, 10, "degC"});
    s.finish();
  }
  {
    Section s = devices.child("imu", true);
    readCommonDevice(s, c.imu, names.imu, {1, 1000, "Hz"}, {1, 4096, "samples"}, ctx);
    s.number("gyro_noise_rad_s", c.imu.gyro_noise_rad_s, {0, 1, "rad/s"});
    s.number("accel_noise_m_s2", c.imu.accel_noise_m_s2, {0, 10, "m/s^2"});
    s.number("attitude_noise_rad", c.imu.attitude_noise_rad, {0, 1, "rad"});
    s.number("magnetic_noise_ut", c.imu.magnetic_noise_ut, {0, 100, "uT"});
    if (s.has("xsens")) {
      Section xsens = s.child("xsens", false);
      xsens.integer("baud", c.imu.xsens.baud, {9600, 4'000'000, "bit/s"});
      xsens.number("magnetic_field_ut_per_unit", c.imu.xsens.magnetic_field_ut_per_unit, {1, 1000, "uT"});
      xsens.finish();
    }
    s.finish();
  }
  {
    Section s = devices.child("wheel_encoders", true);
    readCommonDevice(s, c.wheel_encoders, names.wheel_encoders, {1, 1000, "Hz"}, {1, 4096, "samples"}, ctx);
    s.number("wheel_radius_m", c.wheel_encoders.wheel_radius_m, {0.01, 2, "m"});
    s.number("track_width_m", c.wheel_encoders.track_width_m, {0.05, 5, "m"});
    s.integer("ticks_per_revolution", c.wheel_encoders.ticks_per_revolution, {1, 1 << 24, "ticks"});
    s.number("slip_noise", c.wheel_encoders.slip_noise, {0, 0.5, "(relative)"});
    if (s.has("canopen")) {
      Section co = s.child("canopen", false);
      hal::WheelEncoderOptions::Canopen& o = c.wheel_encoders.canopen;
      co.integer("left_node", o.left_node, {1, 127, "node id"});
      co.integer("right_node", o.right_node, {1, 127, "node id"});
      co.integer("heartbeat_ms", o.heartbeat_ms, {10, 10000, "ms"});
      co.integer("left_sign", o.left_sign, {-1, 1, "(+1 or -1)"});
      co.integer("right_sign", o.right_sign, {-1, 1, "(+1 or -1)"});
      if (o.left_node == o.right_node) ctx.report(co.mark(), co.path() + ".right_node", "must differ from left_node");
      if (o.left_sign == 0 || o.right_sign == 0) ctx.report(co.mark(), co.path(), "signs must be +1 or -1");
      co.finish();
    }
    s.finish();
  }
  devices.finish();
}

/// robot_description: required in real mode (a real robot's mounts must
/// be measured, not assumed), the built-in description otherwise. Its
/// cameras must be the size their devices stream.
void readRobotDescription(Section& top, DaemonConfig& c, Context& ctx) {
  top.string("robot_description", c.robot_description_file, {}, c.mode == RunMode::kReal);
  if (c.robot_description_file.empty()) return;
  std::filesystem::path path(c.robot_description_file);
  if (path.is_relative()) path = std::filesystem::path(ctx.file).parent_path() / path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    ctx.report(top.markOf("robot_description"), "robot_description",
               fmt::format("no robot description at '{}'{}", std::filesystem::weakly_canonical(path, ec).string(),
                           std::filesystem::path(c.robot_description_file).is_relative()
                               ? " (a relative path is taken from the config file's folder)"
                               : ""));
    return;
  }
  auto robot = hal::loadRobotDescription(path.string());
  if (!robot) {
    ctx.report(top.markOf("robot_description"), "robot_description",
               fmt::format("the robot description '{}' is not usable ({} problem{}, below)", path.string(),
                           robot.error().size(), robot.error().size() == 1 ? "" : "s"));
    for (auto& issue : robot.error()) ctx.issues.push_back(std::move(issue));
    return;
  }
  const auto check = [&](const char* device, const hal::CameraDescription& camera, int width, int height) {
    if (camera.model.width == width && camera.model.height == height) return;
    ctx.report(top.markOf("devices"), fmt::format("devices.{}.width", device),
               fmt::format("the device streams {}x{} but the robot description's {} is {}x{} ({})", width, height,
                           device, camera.model.width, camera.model.height, path.string()));
  };
  check("visual_camera", robot->visual_camera, c.visual_camera.width, c.visual_camera.height);
  check("thermal_camera", robot->thermal_camera, c.thermal_camera.width, c.thermal_camera.height);
  c.robot = std::make_shared<const hal::RobotDescription>(std::move(*robot));
}

void readPeopleDetection(Section s, PeopleDetectionConfig& people, Context& ctx) {
  s.boolean("enabled", people.enabled);
  std::string backend(detection::hogBackendName(people.backend));
  s.string("backend", backend, {"cpu", "cuda", "auto"});
  people.backend = detection::parseHogBackend(backend).value_or(detection::HogBackend::kAuto);
  s.string("model", people.model);
  s.integer("threads", people.threads, {1, 64, "threads"});
  s.number("max_rate_hz", people.max_rate_hz, {0, 1000, "Hz (0: every frame)"});
  detection::HogDetectOptions& d = people.detect;
  int stride = d.window_stride.width;
  s.integer("window_stride_px", stride, {1, 256, "px"});
  d.window_stride = {stride, stride};
  s.number("scale_step", d.scale_step, {1.001, 2.0, ""});
  s.number("hit_threshold", d.hit_threshold, {-10, 10, "(SVM margin)"});
  s.integer("min_object_height_px", d.min_object_height, {0, 1 << 16, "px (0: no limit)"});
  s.integer("max_object_height_px", d.max_object_height, {0, 1 << 16, "px (0: no limit)"});
  s.number("nms_iou", people.nms_iou, {0.05, 1.0, ""});
  if (d.max_object_height > 0 && d.min_object_height > d.max_object_height) {
    ctx.report(s.mark(), s.path() + ".min_object_height_px", "must not exceed max_object_height_px");
  }
  if (people.model == "default") {
    people.loaded = std::make_shared<const detection::HogModel>(detection::HogModel::openCvDefaultPeople());
  } else if (people.model == "daimler") {
    people.loaded = std::make_shared<const detection::HogModel>(detection::HogModel::openCvDaimlerPeople());
  } else if (people.enabled) {
    // A model file (cv::HOGDescriptor YAML, as usar-train-hog writes it),
    // relative to the config file.
    std::filesystem::path path(people.model);
    if (path.is_relative()) path = std::filesystem::path(ctx.file).parent_path() / path;
    std::string text;
    std::vector<schema::Issue> unreadable;
    if (!schema::readTextFile(path.string(), "model file", text, unreadable)) {
      ctx.report(s.mark(), s.path() + ".model", fmt::format("{}: {}", path.string(), unreadable.front().message));
    } else if (auto model = detection::parseHogModel(text); !model) {
      ctx.report(s.mark(), s.path() + ".model", fmt::format("{}: {}", path.string(), model.error().message));
    } else {
      people.loaded = std::make_shared<const detection::HogModel>(std::move(*model));
    }
  }
  s.finish();
}

void readDocument(const YAML::Node& root, DaemonConfig& c, Context& ctx) {
  Section top(ctx, root, "", root.Mark());
  if (!root.IsMap()) {
    if (!root.IsDefined() || root.IsNull()) ctx.report(YAML::Mark(), "", "the file is empty");
    return;
  }
  int version = 0;
  top.integer("version", version, {1, 1000, ""}, true);
  if (version != 0 && version != kConfigVersion) {
    ctx.report(root["version"], "version",
               fmt::format("unsupported config version {}; this build reads version {}", version, kConfigVersion));
  }
  c.version = version;

  std::string mode = "sim";
  top.string("mode", mode, {"sim", "real"}, true);
  c.mode = mode == "real" ? RunMode::kReal : RunMode::kSimulated;
  top.string("log_level", c.log_level, {"trace", "debug", "info", "warn", "error"});

  {
    Section s = top.child("simulation", c.mode == RunMode::kSimulated);
    s.string("scenario", c.simulation.scenario);
    if (c.simulation.scenario.rfind("builtin:", 0) != 0) {
      // A scenario file, relative to the config file; its problems are the config's.
      std::filesystem::path path(c.simulation.scenario);
      if (path.is_relative()) path = std::filesystem::path(ctx.file).parent_path() / path;
      std::error_code ec;
      if (!std::filesystem::is_regular_file(path, ec)) {
        // Name the file as resolved, and the line that named it.
        ctx.report(s.markOf("scenario"), s.path() + ".scenario",
                   fmt::format("no scenario file at '{}'{} ({}; or give builtin:circle-room)",
                               std::filesystem::weakly_canonical(path, ec).string(),
                               std::filesystem::exists(path, ec) ? " (not a regular file)" : "",
                               std::filesystem::path(c.simulation.scenario).is_relative()
                                   ? "a relative path is taken from the config file's folder"
                                   : "an absolute path"));
      } else if (auto scenario = hal::sim::loadScenarioFile(path.string()); scenario) {
        c.simulation.scenario_file = std::make_shared<const hal::sim::Scenario>(std::move(*scenario));
      } else {
        for (auto& issue : scenario.error()) ctx.issues.push_back(std::move(issue));
      }
    }
    s.integer("seed", c.simulation.seed, {0, 9.007199254740992e15, ""});
    s.number("speed", c.simulation.speed, {0, 1000, "x real time (0 = as fast as possible)"});
    s.number("duration_s", c.simulation.duration_s, {0, 30 * 24 * 3600.0, "s (0 = no end)"});
    std::string at_end = c.simulation.exit_at_mission_end ? "exit" : "keep-running";
    s.string("at_mission_end", at_end, {"exit", "keep-running"});
    c.simulation.exit_at_mission_end = at_end == "exit";
    std::string merge = c.simulation.real_time_merge ? "real_time" : "lockstep";
    s.string("merge", merge, {"lockstep", "real_time"});
    c.simulation.real_time_merge = merge == "real_time";
    if (c.simulation.real_time_merge && c.simulation.speed <= 0.0) {
      ctx.report(s.mark(), s.path() + ".merge",
                 "real_time needs a paced clock: speed > 0 (0 runs as fast as possible)");
    }
    if (c.mode == RunMode::kReal && s.present()) {
      if (s.has("speed") && c.simulation.speed != 1.0) {
        ctx.report(s.mark(), s.path() + ".speed", "real mode runs in real time; speed must be 1");
      }
      if (s.has("duration_s") && c.simulation.duration_s != 0.0) {
        ctx.report(s.mark(), s.path() + ".duration_s", "real mode has no mission end; duration_s must be 0");
      }
    }
    if (c.mode == RunMode::kReal) {
      c.simulation.speed = 1.0;
      c.simulation.duration_s = 0.0;
    }
    s.finish();
  }
  {
    Section s = top.child("outputs");
    c.outputs.directory = c.mode == RunMode::kReal ? "" : c.outputs.directory;
    s.string("directory", c.outputs.directory);
    s.number("trajectory_rate_hz", c.outputs.trajectory_rate_hz, {0.1, 100, "Hz"});
    s.number("max_mission_hours", c.outputs.max_mission_hours, {0.01, 72, "h"});
    s.number("autosave_period_s", c.outputs.autosave_period_s, {0, 86400, "s"});
    s.string("team", c.outputs.team);
    s.string("country", c.outputs.country);
    s.string("robot_name", c.outputs.robot_name);
    if (s.has("anchor")) {
      Section a = s.child("anchor");
      c.outputs.has_anchor = true;
      a.number("latitude_deg", c.outputs.anchor_latitude_deg, {-80, 84, "deg"}, true);
      a.number("longitude_deg", c.outputs.anchor_longitude_deg, {-180, 180, "deg"}, true);
      a.number("heading_deg", c.outputs.anchor_heading_deg, {-360, 360, "deg"}, true);
      a.finish();
    }
    s.finish();
  }
  {
    Section s = top.child("status");
    s.string("socket", c.status.socket);
    s.integer("max_clients", c.status.max_clients, {1, 1024, "clients"});
    s.integer("max_request_bytes", c.status.max_request_bytes, {64, 1 << 20, "bytes"});
    s.integer("max_pending_reply_bytes", c.status.max_pending_reply_bytes, {4096, 64 << 20, "bytes"});
    s.number("idle_timeout_s", c.status.idle_timeout_s, {1, 86400, "s"});
    s.number("partial_line_timeout_s", c.status.partial_line_timeout_s, {0.1, 3600, "s"});
    s.integer("operator_slots", c.status.operator_slots, {0, 64, "clients"});
    if (c.status.operator_slots >= c.status.max_clients) {
      ctx.report(s.mark(), s.path() + ".operator_slots", "must be below max_clients");
    }
    s.finish();
  }
  {
    Section s = top.child("detection");
    Section t = s.child("thermal");
    t.number("min_celsius", c.detection.thermal.min_celsius, {-20, 200, "degC"});
    t.number("max_celsius", c.detection.thermal.max_celsius, {-20, 200, "degC"});
    t.integer("min_area_px", c.detection.thermal.min_area_px, {1, 100000, "px"});
    if (c.detection.thermal.min_celsius >= c.detection.thermal.max_celsius) {
      ctx.report(t.mark(), t.path() + ".min_celsius", "must be below max_celsius");
    }
    t.finish();
    readPeopleDetection(s.child("people"), c.detection.people, ctx);
    s.finish();
  }
  {
    Section s = top.child("fusion");
    s.number("snapshot_rate_hz", c.fusion.snapshot_rate_hz, {1, 200, "Hz"});
    s.number("wheel_noise_per_m", c.fusion.wheel_noise_per_m, {0, 1, "1/m"});
    s.number("max_sensor_latency_s", c.fusion.max_sensor_latency_s, {0.001, 5, "s"});
    s.number("wheel_speed_sigma_m_s", c.fusion.wheel_speed_sigma_m_s, {1e-4, 10, "m/s"});
    s.number("wheel_yaw_rate_sigma_rad_s", c.fusion.wheel_yaw_rate_sigma_rad_s, {1e-4, 10, "rad/s"});
    s.number("compass_bias_deg", c.fusion.compass_bias_deg, {0, 45, "deg"});
    s.number("compass_bias_time_s", c.fusion.compass_bias_time_s, {0.1, 3600, "s"});
    s.finish();
  }
  {
    Section s = top.child("world_model");
    s.boolean("enabled", c.world_model.enabled);
    s.number("person_box_height_m", c.world_model.person_box_height_m, {0.2, 3.0, "m"});
    s.number("visual_miss_probability", c.world_model.visual_miss_probability, {0.01, 0.99, ""});
    s.number("thermal_miss_probability", c.world_model.thermal_miss_probability, {0.01, 0.99, ""});
    s.number("visual_detection_range_m", c.world_model.visual_detection_range_m, {0.5, 50, "m"});
    s.number("thermal_detection_range_m", c.world_model.thermal_detection_range_m, {0.5, 50, "m"});
    s.number("thermal_max_hotter_border_share", c.world_model.thermal_max_hotter_border_share, {0.01, 1.0, ""});
    s.boolean("use_visual", c.world_model.use_visual);
    s.boolean("use_thermal", c.world_model.use_thermal);
    s.boolean("negative_evidence", c.world_model.negative_evidence);
    s.boolean("triangulation", c.world_model.triangulation);
    s.boolean("journal", c.world_model.journal);
    s.number("journal_fsync_period_s", c.world_model.journal_fsync_period_s, {0.0, 60.0, "s"});
    s.number("snapshot_period_s", c.world_model.snapshot_period_s, {1.0, 86400.0, "s"});
    s.number("map_state_period_s", c.world_model.map_state_period_s, {0.0, 86400.0, "s"});
    s.boolean("resume", c.world_model.resume);
    s.finish();
  }
  {
    Section s = top.child("slam");
    s.boolean("enabled", c.slam.enabled);
    s.number("resolution_m", c.slam.resolution_m, {0.01, 0.5, "m"});
    s.integer("levels", c.slam.levels, {1, 5, ""});
    s.number("update_distance_m", c.slam.update_distance_m, {0.0, 5.0, "m"});
    s.number("update_angle_deg", c.slam.update_angle_deg, {0.0, 180.0, "deg"});
    // Read (into nothing), so that they are not also reported as unknown.
    const bool had_position = s.has("laser_position"), had_yaw = s.has("laser_yaw_deg");
    double ignored_x = 0, ignored_y = 0, ignored_yaw = 0;
    (void)s.point("laser_position", ignored_x, ignored_y, {-1e9, 1e9, "m"});
    s.number("laser_yaw_deg", ignored_yaw, {-1e9, 1e9, "deg"});
    for (const auto& [moved, had] : {std::pair{"laser_position", had_position}, std::pair{"laser_yaw_deg", had_yaw}}) {
      if (!had) continue;
      ctx.report(s.markOf(moved), s.path() + "." + moved,
                 "the laser's mount is in the robot description now (the config's robot_description file: its "
                 "laser.position and laser.yaw_deg)");
    }
    s.number("min_match_score", c.slam.min_match_score, {0.0, 1.0, ""});
    std::string slam_mode = "mapping";
    s.string("mode", slam_mode, {"mapping", "localization"});
    c.slam.localization_only = slam_mode == "localization";
    s.string("map_file", c.slam.map_file);
    (void)s.point("start_position", c.slam.start_x_m, c.slam.start_y_m, {-1e5, 1e5, "m"});
    s.number("start_yaw_deg", c.slam.start_yaw_deg, {-180.0, 180.0, "deg"});
    s.number("localization_min_fit", c.slam.localization_min_fit, {0.05, 1.0, ""});
    s.boolean("loop_closure", c.slam.loop_closure);
    s.integer("submap_scans", c.slam.submap_scans, {2, 10000, "scans"});
    s.integer("matching_scans", c.slam.matching_scans, {0, 100000, "scans"});
    s.integer("optimize_every_n_nodes", c.slam.optimize_every_n_nodes, {1, 100000, "nodes"});
    if (c.slam.localization_only && c.slam.map_file.empty()) {
      ctx.report(s.mark(), s.path() + ".map_file", "mode 'localization' needs the map_file to localise on");
    } else if (!c.slam.map_file.empty()) {
      std::filesystem::path path(c.slam.map_file);
      if (path.is_relative()) path = std::filesystem::path(ctx.file).parent_path() / path;
      auto map = readMapServerPair(path.string());
      if (map) {
        c.slam.map = std::make_shared<const slam::LogOddsGrid>(std::move(*map));
      } else {
        ctx.report(s.mark(), s.path() + ".map_file", map.error().message);
      }
    }
    s.finish();
  }
  {
    Section devices = top.child("devices", true);
    readDevices(devices, c, ctx);
  }
  readRobotDescription(top, c, ctx);
  if (c.mode == RunMode::kSimulated) {
    for (const hal::DeviceOptions* d :
         {static_cast<const hal::DeviceOptions*>(&c.laser), static_cast<const hal::DeviceOptions*>(&c.visual_camera),
          static_cast<const hal::DeviceOptions*>(&c.thermal_camera), static_cast<const hal::DeviceOptions*>(&c.imu),
          static_cast<const hal::DeviceOptions*>(&c.wheel_encoders)}) {
      if (!d->backend.empty() && drivers::isHardwareBackend(d->backend)) {
        ctx.report(root["devices"], "devices",
                   fmt::format("mode 'sim' runs on simulated time and cannot drive hardware backend '{}' of device "
                               "'{}'; use mode 'real' for hardware-in-the-loop runs",
                               d->backend, d->id));
      }
    }
  }
  std::set<std::string> ids;
  for (const auto* id : {&c.laser.id, &c.visual_camera.id, &c.thermal_camera.id, &c.imu.id, &c.wheel_encoders.id}) {
    if (!id->empty() && !ids.insert(*id).second) {
      ctx.report(root["devices"], "devices", fmt::format("device id '{}' is used twice", *id));
    }
  }
  top.finish();
}

}  // namespace

Pose2D DaemonConfig::laserInRobot() const noexcept {
  return {robot->laser.x_m, robot->laser.y_m, robot->laser.yaw_rad};
}

DiffDriveParameters DaemonConfig::diffDrive() const {
  DiffDriveParameters p;
  p.wheel_radius_m = wheel_encoders.wheel_radius_m;
  p.track_width_m = wheel_encoders.track_width_m;
  p.ticks_per_revolution = wheel_encoders.ticks_per_revolution;
  p.wheel_noise_per_m = fusion.wheel_noise_per_m;
  return p;
}

ConfigResult loadConfigText(const std::string& text, const std::string& file) {
  DaemonConfig config;
  config.source_file = file;
  auto issues =
      schema::parseDocument(text, file, [&](const YAML::Node& root, Context& ctx) { readDocument(root, config, ctx); });
  if (!issues.empty()) return tl::unexpected(std::move(issues));
  return config;
}

ConfigResult loadConfigFile(const std::string& path) {
  std::string text;
  std::vector<ConfigIssue> issues;
  if (!schema::readTextFile(path, "config file", text, issues)) return tl::unexpected(std::move(issues));
  return loadConfigText(text, path);
}

}  // namespace usard::daemon
