#include "usard/tools/simulated_log.hpp"

#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>

#include <fmt/format.h>

#include "usard/core/slam/front_end.hpp"

namespace usard::tools {
namespace {

/// Gaussian samples from mt19937_64's raw bits (Box-Muller): the standard's
/// distributions differ between libraries, and a log must be the same
/// everywhere for the same seed.
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : engine_(seed) {}
  double operator()(double sigma) {
    if (has_spare_) {
      has_spare_ = false;
      return sigma * spare_;
    }
    const double u1 = (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * std::numbers::pi * u2);
    has_spare_ = true;
    return sigma * r * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 engine_;
  double spare_{0.0};
  bool has_spare_{false};
};

constexpr double kNoReturnM = 81.83;

}  // namespace

SimulatedLogOptions buildingLogOptions(std::uint64_t seed) {
  std::mt19937_64 draw(seed * 0x9e3779b97f4a7c15ULL + 1);
  const auto unit = [&] { return static_cast<double>(draw() >> 11) * 0x1.0p-53; };
  SimulatedLogOptions o;
  o.seed = seed;
  o.beams = unit() < 0.7 ? 180 : 361;
  o.step_m = 0.25 + 0.75 * unit();
  o.range_noise_m = 0.005 + 0.025 * unit();
  o.max_range_m = unit() < 0.5 ? 40.0 : 80.0;
  return o;
}

SimulatedLog simulateCarmenLog(const hal::sim::SimWorld& world, const SimulatedLogOptions& options) {
  SimulatedLog out;
  Gaussian noise(options.seed);
  const auto& motion = world.motion();
  if (motion.empty()) return out;
  const auto geometry = slam::carmenBeamGeometry(static_cast<std::size_t>(options.beams));
  const TimePoint start = motion.front().time;
  const TimePoint end = motion.back().time;
  const auto period = std::chrono::duration_cast<Duration>(std::chrono::duration<double>(options.sample_period_s));
  std::optional<Pose2D> last_truth;
  Pose2D odometry{};
  for (TimePoint t = start; t <= end; t += period) {
    const Pose2D truth = world.robotAt(t).pose;
    if (last_truth) {
      const Pose2D step = slam::between(*last_truth, truth);
      if (std::hypot(step.x, step.y) < options.step_m && std::fabs(step.yaw) < options.step_rad) continue;
      // The increment in the previous pose's frame, with the recipe's noise.
      const double dt = std::hypot(step.x, step.y);
      const double sxy = 0.10 * dt + 0.01;
      const double sth = 0.10 * std::fabs(step.yaw) + 0.02 * dt + 0.005;
      Pose2D noisy = step;
      if (options.noisy_odometry) {
        noisy.x += noise(sxy);
        noisy.y += noise(sxy);
        noisy.yaw += noise(sth);
      }
      odometry = slam::compose(odometry, noisy);
      odometry.yaw = normalizeAngle(odometry.yaw);
    } else {
      odometry = options.noisy_odometry ? Pose2D{} : truth;
    }
    last_truth = truth;
    slam::CarmenLaserScan scan;
    scan.time_s = std::chrono::duration<double>(t - start).count();
    scan.ranges_m.reserve(static_cast<std::size_t>(options.beams));
    for (int i = 0; i < options.beams; ++i) {
      const double angle = truth.yaw + geometry.angle_min_rad + geometry.angle_increment_rad * i;
      const double r = world.castRay({truth.x, truth.y}, angle, options.max_range_m);
      const double measured = std::isfinite(r) ? std::max(0.0, r + noise(options.range_noise_m)) : kNoReturnM;
      scan.ranges_m.push_back(static_cast<float>(measured));
    }
    scan.pose = odometry;
    scan.odometry = odometry;
    out.log.scans.push_back(std::move(scan));
    out.reference.push_back({out.log.scans.back().time_s, truth});
  }
  return out;
}

std::string formatCarmenLog(const SimulatedLog& log, const std::string& comment) {
  std::string text = "# " + comment + "\n";
  for (const auto& s : log.log.scans) {
    text += fmt::format("FLASER {}", s.ranges_m.size());
    for (float r : s.ranges_m) text += fmt::format(" {:.3f}", r);
    const std::string pose = fmt::format("{:.6f} {:.6f} {:.6f}", s.pose.x, s.pose.y, s.pose.yaw);
    const std::string odom = fmt::format("{:.6f} {:.6f} {:.6f}", s.odometry.x, s.odometry.y, s.odometry.yaw);
    text += fmt::format(" {} {} {:.6f} usar-sim {:.6f}\n", pose, odom, s.time_s, s.time_s);
  }
  return text;
}

std::string formatReference(const SimulatedLog& log) {
  std::string text = "# idx t ref_x ref_y ref_theta (the simulator's true laser pose)\n";
  for (std::size_t i = 0; i < log.reference.size(); ++i) {
    const auto& r = log.reference[i];
    text += fmt::format("{} {:.6f} {:.6f} {:.6f} {:.6f}\n", i, r.time_s, r.pose.x, r.pose.y, r.pose.yaw);
  }
  return text;
}

}  // namespace usard::tools
