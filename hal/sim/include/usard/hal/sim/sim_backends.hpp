#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "usard/core/fault_schedule.hpp"

#include "usard/core/time.hpp"
#include "usard/hal/backend_registry.hpp"
#include "usard/hal/sim/sim_world.hpp"

namespace usard::hal::sim {

/// What all simulated devices of one run share.
struct SimContext {
  std::shared_ptr<const SimWorld> world;
  std::uint64_t seed{0};
  /// Devices stop producing at this simulated time; TimePoint::max() for never.
  TimePoint mission_end{TimePoint::max()};
  /// Injected faults per sensor class (see Scenario::faults).
  std::map<std::string, std::vector<FaultSpec>> faults;
  /// How far random faults are drawn ahead.
  Duration fault_horizon{std::chrono::hours(24)};
};

/// Registers the "sim" backend of every sensor class.
void registerSimBackends(BackendRegistry& registry, const SimContext& context);

/// A reproducible 64-bit seed for one device from the run's seed and the
/// device id, so adding a device does not change the others' noise.
std::uint64_t deviceSeed(std::uint64_t run_seed, std::string_view device_id) noexcept;

}  // namespace usard::hal::sim
