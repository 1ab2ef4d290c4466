#pragma once

// How the simulated cameras turn the scene into frames: the camera pose at
// a time, auto-exposure and motion blur for the visual camera, flat-field
// correction freezes and fixed-pattern noise for the thermal camera. The
// device backends and the `usar-sim render` tool share these, so a dumped
// frame is the frame the daemon sees at that time.

#include <cstdint>
#include <vector>

#include "usard/core/time.hpp"
#include "usard/hal/sim/renderer.hpp"
#include "usard/hal/sim/sim_world.hpp"

namespace usard::hal::sim {

inline constexpr int kThermalSupersample = 2;
/// The Lepton closes its shutter for a flat-field correction every few
/// minutes; frames freeze meanwhile.
inline constexpr Duration kFfcInterval = std::chrono::seconds(150);
inline constexpr Duration kFfcFreeze = std::chrono::milliseconds(600);

CameraPose cameraPoseAt(const SimWorld& world, TimePoint t, const SensorMount& mount) noexcept;

struct VisualFrame {
  float exposure_s{0};
  float gain{1};
  float blur_px{0};
};

/// Renders the visual camera's frame at world time t into `rgb`.
VisualFrame renderVisualFrame(const SimWorld& world, SceneRenderer& renderer, TimePoint t, std::uint64_t seed,
                              std::uint8_t* rgb, std::size_t stride) noexcept;

/// The time whose image the thermal camera shows at t: t itself, or the
/// start of the flat-field freeze it is in.
TimePoint thermalImageTime(TimePoint t) noexcept;

/// Renders the thermal camera's frame at world time t into `ck` (centi-kelvin).
void renderThermalFrame(const SimWorld& world, SceneRenderer& renderer, TimePoint t, std::uint64_t seed,
                        double noise_celsius, const std::vector<float>& column_offsets, std::uint16_t* ck,
                        std::size_t stride_px) noexcept;

/// The microbolometer's per-column offsets [°C], fixed for a device.
std::vector<float> thermalColumnOffsets(std::uint64_t seed, int width);

}  // namespace usard::hal::sim
