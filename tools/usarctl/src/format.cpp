#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "usard/usarctl/client.hpp"

namespace usard::usarctl {
namespace {
double num(const nlohmann::json& j, const char* key, double fallback = 0.0) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}
std::string str(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}
std::uint64_t count(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number_unsigned() ? it->get<std::uint64_t>() : 0;
}
}  // namespace

std::string formatStatus(const nlohmann::json& s, bool color) {
  const char* green = color ? "\033[32m" : "";
  const char* yellow = color ? "\033[33m" : "";
  const char* red = color ? "\033[31m" : "";
  const char* reset = color ? "\033[0m" : "";
  const nlohmann::json devices = s.value("devices", nlohmann::json::object());
  bool degraded = false;
  for (const auto& [name, d] : devices.items()) {
    const std::string st = str(d, "state");
    degraded = degraded || st == "error" || st == "stalled";
  }
  std::ostringstream out;
  const char* dot_color = degraded ? yellow : green;
  out << dot_color << "●" << reset << " usard " << str(s, "version") << " - " << str(s, "mode") << " mode"
      << (degraded ? ", degraded" : "") << (s.value("mission_complete", false) ? ", mission complete" : "") << "\n";
  const auto clock = s.value("clock", nlohmann::json::object());
  out << fmt::format("{:>12} {:.1f} s (clock {:.2f} s{}, speed {}x)\n", "Uptime:", num(s, "uptime_s"),
                     num(clock, "now_s"), clock.value("simulated", false) ? " simulated" : "", num(clock, "speed", 1));
  out << fmt::format("{:>12} {}\n", "Config:", str(s, "config"));
  out << fmt::format("{:>12} {}\n", "Socket:", str(s, "socket"));
  out << fmt::format("{:>12} {}\n", "Outputs:", str(s, "outputs"));
  const auto pose = s.value("pose", nlohmann::json::object());
  const auto cov = pose.value("covariance", nlohmann::json::array());
  const double sx = cov.size() == 9 && cov[0].is_number() ? std::sqrt(std::max(0.0, cov[0].get<double>())) : 0;
  const double sy = cov.size() == 9 && cov[4].is_number() ? std::sqrt(std::max(0.0, cov[4].get<double>())) : 0;
  const double syaw = cov.size() == 9 && cov[8].is_number() ? std::sqrt(std::max(0.0, cov[8].get<double>())) : 0;
  out << fmt::format("{:>12} x {:.3f} m, y {:.3f} m, yaw {:.3f} rad (1σ {:.3f} m, {:.3f} m, {:.3f} rad; {})\n",
                     "Pose:", num(pose, "x_m"), num(pose, "y_m"), num(pose, "yaw_rad"), sx, sy, syaw,
                     str(pose, "source"));
  const auto map = s.value("map", nlohmann::json::object());
  out << fmt::format("{:>12} {}\n", "Map:",
                     map.value("built", false)
                         ? fmt::format("{:.1f} m x {:.1f} m at {:.3f} m, {} updates", num(map, "width_m"),
                                       num(map, "height_m"), num(map, "resolution_m"), count(map, "updates"))
                         : "not built");
  const auto slam = s.value("slam", nlohmann::json::object());
  if (slam.value("enabled", false)) {
    const std::string loc = str(slam, "localization");
    const auto age = slam.find("scan_age_s");
    out << fmt::format("{:>12} {}{}{}{}{}, last match score {:.2f}, {} searches\n",
                       "SLAM:", loc == "tracking" ? green : (loc == "lost" ? red : yellow), loc, reset,
                       loc == "dead-reckoning" && age != slam.end() && age->is_number()
                           ? fmt::format(" (no scan for {:.1f} s)", age->get<double>())
                           : "",
                       slam.value("localization_only", false) ? " on a saved map" : "", num(slam, "match_score"),
                       count(slam, "searches"));
    const auto rejected = slam.value("filter_rejections", nlohmann::json::object());
    if (count(rejected, "imu_attitude") + count(rejected, "wheels") + count(rejected, "compass") +
            count(rejected, "slam_pose") + count(rejected, "compass_disturbed") >
        0) {
      out << fmt::format(
          "{:>12} rejected by the filter: {} IMU attitude, {} wheel, {} compass ({} disturbed), {} "
          "SLAM pose\n",
          "Filter:", count(rejected, "imu_attitude"), count(rejected, "wheels"), count(rejected, "compass"),
          count(rejected, "compass_disturbed"), count(rejected, "slam_pose"));
    }
    const auto loop = slam.value("loop_closure", nlohmann::json::object());
    if (loop.value("enabled", false)) {
      const auto c = loop.value("correction", nlohmann::json::object());
      const auto q = loop.value("queue", nlohmann::json::object());
      out << fmt::format(
          "{:>12} {} closures ({} set aside, {} ambiguous) over {} submaps, correction ({:.3f} m, {:.3f} m, {:.4f} "
          "rad), last optimisation {:.1f} ms, {} nodes dropped\n",
          "Loops:", count(loop, "loop_closures"), count(loop, "rejected_closures"), count(loop, "ambiguous_closures"),
          count(loop, "submaps"), num(c, "x_m"), num(c, "y_m"), num(c, "yaw_rad"), num(loop, "last_optimization_ms"),
          count(q, "nodes_dropped"));
    }
  }
  out << fmt::format("{:>12} {} victims, {} hazmats", "World:", count(s, "victims"), count(s, "hazmats"));
  const auto world = s.value("world_model", nlohmann::json::object());
  const auto victims_by = world.value("by_state", nlohmann::json::object()).value("victims", nlohmann::json::object());
  if (!victims_by.empty()) {
    out << fmt::format(" (victims: {} active, {} confirmed, {} pending, {} discarded)", count(victims_by, "active"),
                       count(victims_by, "confirmed"), count(victims_by, "pending"), count(victims_by, "discarded"));
  }
  out << "\n";
  if (const auto newest = world.value("newest", nlohmann::json()); newest.is_object()) {
    out << fmt::format("{:>12} {} {} at ({:.2f}, {:.2f}, {:.2f}) m, confidence {:.2f}, {}, first seen t={:.1f} s\n",
                       "Newest:", str(newest, "class"), count(newest, "id"), num(newest, "x_m"), num(newest, "y_m"),
                       num(newest, "z_m"), num(newest, "confidence"), str(newest, "state"),
                       num(newest, "first_seen_s"));
  }
  const auto people = s.value("detection", nlohmann::json::object()).value("people", nlohmann::json::object());
  if (people.value("enabled", false)) {
    const std::string reason = people.value("fallback_reason", nlohmann::json()).is_string()
                                   ? " (" + str(people, "backend_requested") + " unavailable)"
                                   : "";
    out << fmt::format("{:>12} people ({} model{}) on {}{}, {} frames, last {:.1f} ms, {} errors; {} seen\n",
                       "Detection:", str(people, "model"), people.value("calibrated", false) ? ", calibrated" : "",
                       str(people, "backend"), reason, count(people, "frames"), num(people, "last_frame_ms"),
                       count(people, "errors"), count(s.value("fusion", nlohmann::json::object()), "people_seen"));
  }
  out << fmt::format("{:>12} {:.0f}%\n", "CPU:", 100.0 * num(s, "cpu_load"));
  const auto fusion = s.value("fusion", nlohmann::json::object());
  out << fmt::format("{:>12} fused until {:.2f} s, {} scans, {} IMU, {} wheel, {} detection batches\n",
                     "Fusion:", num(fusion, "fused_until_s"), count(fusion, "laser_scans"),
                     count(fusion, "imu_samples"), count(fusion, "wheel_samples"), count(fusion, "detection_batches"));
  out << fmt::format("{:>12} {} overflows in all\n", "Queues:", count(s, "overflows_total"));
  out << fmt::format("{:>12}\n", "Devices:");
  out << fmt::format("    {:<15} {:<10} {:<8} {:<10} {:>15} {:>9} {:>7} {:>7} {:>7}\n", "DEVICE", "ID", "BACKEND",
                     "STATE", "RATE Hz", "AGE s", "ERRORS", "DROPS", "OVERFL");
  for (const auto& [name, d] : devices.items()) {
    const std::string st = str(d, "state");
    const char* c = st == "streaming" || st == "finished" ? green : (st == "error" || st == "stalled" ? red : yellow);
    const auto age = d.find("last_sample_age_s");
    out << fmt::format("    {:<15} {:<10} {:<8} {}{:<10}{} {:>7.1f}/{:<7.1f} {:>9} {:>7} {:>7} {:>7}\n", name,
                       str(d, "id"), str(d, "backend"), c, st, reset, num(d, "rate_hz"), num(d, "configured_rate_hz"),
                       age != d.end() && age->is_number() ? fmt::format("{:.3f}", age->get<double>()) : "-",
                       count(d, "errors"), count(d, "drops"), count(d, "overflows"));
    const std::string info = str(d, "device_info");
    if (!info.empty()) out << "      device: " << info << "\n";
    if (const auto device_clock = d.find("clock"); device_clock != d.end() && device_clock->is_object()) {
      const auto drift = device_clock->find("drift_ppm");
      out << fmt::format("      clock: {} drift, {:.2f} ms jitter, {:.2f} ms latency ({}), {} jumps\n",
                         drift != device_clock->end() && drift->is_number()
                             ? fmt::format("{:+.1f} ppm", drift->get<double>())
                             : std::string("no"),
                         num(*device_clock, "jitter_ms"), num(*device_clock, "latency_ms"),
                         str(*device_clock, "source"), count(*device_clock, "jumps"));
    }
    // Detected by fusion: an input that disagrees with the others is left out.
    const auto suspects = s.value("slam", nlohmann::json::object()).value("suspect_inputs", nlohmann::json::object());
    if (const auto it = suspects.find(name); it != suspects.end() && it->is_string()) {
      out << "      " << red << "suspect: " << it->get<std::string>() << "; left out of the filter" << reset << "\n";
    }
    if (const std::string fault = str(d, "injected_fault"); !fault.empty() && fault != "none") {
      out << "      " << red << "fault: " << fault << " (injected)" << reset << "\n";
    }
    if (const auto mission = d.find("mission"); mission != d.end() && mission->is_object()) {
      const auto incidents = mission->value("incidents", nlohmann::json::array());
      if (incidents.is_array() && !incidents.empty()) {
        std::string text;
        for (const auto& i : incidents) {
          if (!i.is_string()) continue;
          text += (text.empty() ? "" : "; ") + i.get<std::string>();
        }
        out << "      this mission: " << text << "\n";
      }
    }
    if (count(d, "reconnects") > 0) out << "      reconnects: " << count(d, "reconnects") << "\n";
    const std::string err = str(d, "last_error");
    if (!err.empty()) out << "      last error: " << err << "\n";
  }
  return out.str();
}

std::string formatObjects(const nlohmann::json& result, const std::string& list_name) {
  const auto list = result.value(list_name, nlohmann::json::array());
  std::ostringstream out;
  if (!list.is_array() || list.empty()) {
    out << "no " << list_name << " yet\n";
    return out.str();
  }
  const bool hazmat = list_name == "hazmats";
  out << fmt::format("{:>5}  {:<10} {:>8} {:>8} {:>6} {:>7} {:>6}  {:>7} {:>7}  {:>9} {:>9}{}\n", "id", "state", "x_m",
                     "y_m", "z_m", "sigma_m", "conf", "visual", "thermal", "first_s", "last_s",
                     hazmat ? "  label" : "");
  for (const auto& o : list) {
    const auto cov = o.value("covariance_m2", nlohmann::json::array());
    // The horizontal 1-sigma radius: the square root of the larger
    // eigenvalue of the xy block.
    double sigma = 0.0;
    if (cov.size() == 6 && cov[0].is_number() && cov[1].is_number() && cov[3].is_number()) {
      const double a = cov[0].get<double>(), b = cov[1].get<double>(), d = cov[3].get<double>();
      sigma = std::sqrt(std::max(0.0, 0.5 * (a + d) + std::sqrt(0.25 * (a - d) * (a - d) + b * b)));
    }
    const auto hits = o.value("hits", nlohmann::json::object());
    const auto misses = o.value("misses", nlohmann::json::object());
    const auto seen = [&](const char* sensor) {
      return fmt::format("{}/{}", count(hits, sensor), count(misses, sensor));
    };
    out << fmt::format("{:>5}  {:<10} {:>8.2f} {:>8.2f} {:>6.2f} {:>7.2f} {:>6.2f}  {:>7} {:>7}  {:>9.1f} {:>9.1f}{}\n",
                       count(o, "id"), str(o, "state"), num(o, "x_m"), num(o, "y_m"), num(o, "z_m"), sigma,
                       num(o, "confidence"), seen("visual"), seen("thermal"), num(o, "first_seen_s"),
                       num(o, "last_update_s"), hazmat ? "  " + str(o, "label") : "");
  }
  out << fmt::format("{} {} in the {} frame; visual and thermal: hits/misses\n", list.size(), list_name,
                     str(result, "frame"));
  return out.str();
}

std::string formatPose(const nlohmann::json& pose) {
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  const auto cov = pose.value("covariance", nlohmann::json::array());
  const auto sigma = [&](std::size_t i) {
    return cov.size() == 9 && cov[i].is_number() ? std::sqrt(std::max(0.0, cov[i].get<double>())) : 0.0;
  };
  std::string line =
      fmt::format("x {:.3f} m, y {:.3f} m, yaw {:.1f}° (1σ {:.3f} m, {:.3f} m, {:.1f}°) in the {} frame at t={:.2f} s",
                  num(pose, "x_m"), num(pose, "y_m"), num(pose, "yaw_rad") * kDeg, sigma(0), sigma(4), sigma(8) * kDeg,
                  str(pose, "frame"), num(pose, "time_s"));
  line += fmt::format("; roll {:.1f}°, pitch {:.1f}°, compass {:.1f}°", num(pose, "roll_rad") * kDeg,
                      num(pose, "pitch_rad") * kDeg, num(pose, "compass_heading_rad") * kDeg);
  if (const std::string source = str(pose, "source"); !source.empty()) line += " (" + source + ")";
  return line + "\n";
}

}  // namespace usard::usarctl
