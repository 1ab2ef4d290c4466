#include "usard/hal/sim/camera_models.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace usard::hal::sim {
namespace {

std::uint32_t mixSeed(std::uint64_t seed, std::int64_t t_ns) noexcept {
  std::uint64_t z = seed + static_cast<std::uint64_t>(t_ns) * 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30U)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27U)) * 0x94d049bb133111ebULL;
  return static_cast<std::uint32_t>(z ^ (z >> 31U)) | 1U;
}

}  // namespace

CameraPose cameraPoseAt(const SimWorld& world, TimePoint t, const SensorMount& mount) noexcept {
  return CameraPose::fromSensorFrame(world.sensorPose(t, mount));
}

VisualFrame renderVisualFrame(const SimWorld& world, SceneRenderer& renderer, TimePoint t, std::uint64_t seed,
                              std::uint8_t* rgb, std::size_t stride) noexcept {
  const Scene& scene = world.scene();
  const SensorMount& mount = world.sensors().visual_camera;
  // Auto-exposure follows the light around the robot over the last second,
  // so it lags when the robot drives from a bright room into a dark corridor.
  float level = 0;
  for (int k = 0; k < 5; ++k) {
    const TimePoint past = t - std::chrono::milliseconds(250) * k;
    const RobotMotion m = world.robotAt(past < TimePoint{} ? TimePoint{} : past);
    level += scene.lightLevel(static_cast<float>(m.pose.x), static_cast<float>(m.pose.y)) / 5.0F;
  }
  constexpr float kReferenceExposure = 1.0F / 120.0F;  // a well-lit office, level 1
  VisualFrame frame;
  frame.exposure_s = std::clamp(kReferenceExposure / std::max(level, 0.01F), 1.0F / 2000.0F, 1.0F / 15.0F);
  frame.gain = frame.exposure_s / kReferenceExposure;
  const RobotMotion now = world.robotAt(t);
  frame.blur_px = static_cast<float>(std::fabs(now.yaw_rate_rad_s)) * frame.exposure_s * renderer.intrinsics().fx;

  renderer.rasterize(scene, cameraPoseAt(world, t, mount));
  VisualFrameSettings settings;
  settings.gain = frame.gain;
  settings.blur_px = frame.blur_px;
  settings.noise_sigma = static_cast<float>(world.noise().visual_read_noise);
  settings.noise_seed = mixSeed(seed, toNanos(t));
  renderer.shadeVisual(scene, settings, rgb, stride);
  return frame;
}

TimePoint thermalImageTime(TimePoint t) noexcept {
  const Duration since_start = t.time_since_epoch();
  if (since_start < kFfcInterval) return t;
  const Duration into = since_start % kFfcInterval;
  return into < kFfcFreeze ? t - into : t;
}

void renderThermalFrame(const SimWorld& world, SceneRenderer& renderer, TimePoint t, std::uint64_t seed,
                        double noise_celsius, const std::vector<float>& column_offsets, std::uint16_t* ck,
                        std::size_t stride_px) noexcept {
  const TimePoint shown = thermalImageTime(t);
  renderer.rasterize(world.scene(), cameraPoseAt(world, shown, world.sensors().thermal_camera));
  ThermalFrameSettings settings;
  settings.noise_celsius = static_cast<float>(noise_celsius);
  settings.noise_seed = mixSeed(seed, toNanos(shown));
  settings.column_offsets_c =
      column_offsets.size() >= static_cast<std::size_t>(renderer.intrinsics().width) ? &column_offsets : nullptr;
  renderer.shadeThermal(world.scene(), settings, ck, stride_px);
}

std::vector<float> thermalColumnOffsets(std::uint64_t seed, int width) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> offset(0.0F, 0.04F);
  std::vector<float> out(static_cast<std::size_t>(std::max(width, 0)));
  for (float& v : out) v = offset(rng);
  return out;
}

}  // namespace usard::hal::sim
