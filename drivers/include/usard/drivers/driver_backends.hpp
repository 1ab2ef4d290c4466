#pragma once

#include <string_view>
#include <vector>

#include "usard/hal/backend_registry.hpp"

namespace usard::drivers {

/// Registers every real-device backend compiled into this build.
void registerDriverBackends(hal::BackendRegistry& registry);

/// Backend names the configuration accepts per sensor class, whether or not
/// this build has them yet; the registry says which ones exist.
struct KnownBackendNames {
  std::vector<std::string_view> laser;
  std::vector<std::string_view> visual_camera;
  std::vector<std::string_view> thermal_camera;
  std::vector<std::string_view> imu;
  std::vector<std::string_view> wheel_encoders;
};
const KnownBackendNames& knownBackendNames();

/// Whether `backend` talks to real hardware (and so needs an endpoint).
bool isHardwareBackend(std::string_view backend);

}  // namespace usard::drivers
