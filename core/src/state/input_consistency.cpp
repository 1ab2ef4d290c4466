#include "usard/core/state/input_consistency.hpp"

#include <algorithm>
#include <cmath>

namespace usard::state {

std::string_view toString(MotionInput input) noexcept {
  switch (input) {
    case MotionInput::kGyro: return "imu";
    case MotionInput::kWheels: return "wheel_encoders";
    case MotionInput::kLaser: return "laser";
    case MotionInput::kCount: break;
  }
  return "?";
}

InputConsistency::InputConsistency(const ConsistencyOptions& options) : options_(options) {}

void InputConsistency::restartWindow() noexcept {
  window_ = {};
}

void InputConsistency::addInterval(double dt_s, double scan_dyaw, double scan_distance, std::optional<double> gyro_dyaw,
                                   std::optional<double> wheel_dyaw, std::optional<double> wheel_distance) noexcept {
  if (!(dt_s > 0.0) || dt_s > 1.0 || !std::isfinite(scan_dyaw) || !std::isfinite(scan_distance)) {
    restartWindow();  // a gap: the motion over it says nothing reliable
    return;
  }
  window_.dt += dt_s;
  window_.scan_dyaw += scan_dyaw;
  window_.scan_distance += scan_distance;
  if (gyro_dyaw && std::isfinite(*gyro_dyaw)) {
    window_.gyro_dyaw += *gyro_dyaw;
  } else {
    window_.gyro_missing = true;
  }
  if (wheel_dyaw && wheel_distance && std::isfinite(*wheel_dyaw) && std::isfinite(*wheel_distance)) {
    window_.wheel_dyaw += *wheel_dyaw;
    window_.wheel_distance += *wheel_distance;
  } else {
    window_.wheels_missing = true;
  }
  if (window_.dt >= options_.window_s) {
    evaluate();
    restartWindow();
  }
}

void InputConsistency::evaluate() noexcept {
  const Window& w = window_;
  const double dt = w.dt;
  const double yaw_limit = options_.max_yaw_rate_error;
  const bool gyro = !w.gyro_missing;
  const bool wheels = !w.wheels_missing;
  const double gyro_vs_scan = std::fabs(w.gyro_dyaw - w.scan_dyaw) / dt;
  const double wheels_vs_scan = std::fabs(w.wheel_dyaw - w.scan_dyaw) / dt;
  const double wheels_vs_gyro = std::fabs(w.wheel_dyaw - w.gyro_dyaw) / dt;
  // A suspect input is no witness against the others.
  const bool gyro_witness = gyro && !suspect(MotionInput::kGyro);
  const bool wheels_witness = wheels && !suspect(MotionInput::kWheels);
  const bool laser_witness = !suspect(MotionInput::kLaser);
  // Gyro and wheels agree with each other and not with the scans: the
  // scans (a laser matched into a wrong place) are the odd one out.
  const bool laser_odd = gyro_witness && wheels_witness && wheels_vs_gyro <= yaw_limit && gyro_vs_scan > yaw_limit &&
                         wheels_vs_scan > yaw_limit;

  std::optional<bool> gyro_bad;
  if (gyro && laser_witness && !laser_odd) {
    // Against the scans; the wheels, when they are there, must side with
    // the scans for the gyro to be the one that is wrong.
    gyro_bad = gyro_vs_scan > yaw_limit && (!wheels_witness || wheels_vs_scan <= yaw_limit);
  }
  vote(MotionInput::kGyro, gyro_bad, Why::kYawAgainstOthers);

  std::optional<bool> wheels_bad;
  Why wheels_why = Why::kYawAgainstOthers;
  if (wheels && laser_witness && !laser_odd) {
    const bool yaw_bad = wheels_vs_scan > yaw_limit && (!gyro_witness || gyro_vs_scan <= yaw_limit);
    const double scan_speed = w.scan_distance / dt;
    const double distance_error = std::fabs(w.wheel_distance - w.scan_distance) / dt;
    const bool distance_bad = distance_error > options_.max_speed_error + options_.speed_error_fraction * scan_speed;
    wheels_bad = yaw_bad || distance_bad;
    if (distance_bad) wheels_why = Why::kDistanceAgainstScans;
  }
  vote(MotionInput::kWheels, wheels_bad, wheels_why);

  std::optional<bool> laser_bad;
  if (laser_odd) {
    laser_bad = true;
  } else if ((gyro_witness && gyro_vs_scan <= yaw_limit) || (wheels_witness && wheels_vs_scan <= yaw_limit)) {
    laser_bad = false;
  }
  vote(MotionInput::kLaser, laser_bad, Why::kYawAgainstOthers);
}

void InputConsistency::vote(MotionInput input, std::optional<bool> disagrees, Why why) noexcept {
  if (!disagrees) return;  // no evidence either way in this window
  InputState& s = state(input);
  if (*disagrees) {
    ++s.bad_windows;
    s.good_windows = 0;
    if (!s.suspect && s.bad_windows >= options_.windows_to_suspect) {
      s.suspect = true;
      s.why = why;
      ++s.suspicions;
    }
    return;
  }
  ++s.good_windows;
  s.bad_windows = 0;
  if (s.suspect && !s.stuck && s.good_windows >= options_.windows_to_clear) {
    s.suspect = false;
    s.why = Why::kNone;
  }
}

void InputConsistency::noteIdentical(MotionInput input, bool identical) noexcept {
  InputState& s = state(input);
  if (identical) {
    ++s.identical_run;
    if (!s.stuck && s.identical_run >= options_.identical_samples_stuck) {
      s.stuck = true;
      if (!s.suspect) ++s.suspicions;
      s.suspect = true;
      s.why = Why::kStuck;
    }
    return;
  }
  s.identical_run = 0;
  if (s.stuck) {
    s.stuck = false;
    if (s.why == Why::kStuck) {
      // Changing samples again; the windows decide from here on.
      s.suspect = false;
      s.why = Why::kNone;
      s.bad_windows = s.good_windows = 0;
    }
  }
}

std::string_view InputConsistency::reason(MotionInput input) const noexcept {
  const InputState& s = state(input);
  if (!s.suspect) return {};
  switch (s.why) {
    case Why::kStuck: return "stuck: it repeats its samples bit for bit";
    case Why::kYawAgainstOthers: return "its turn rate disagrees with the other inputs";
    case Why::kDistanceAgainstScans: return "its distance disagrees with the scan matches (slip, or stuck wheels)";
    case Why::kNone: break;
  }
  return {};
}

}  // namespace usard::state
