#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace usard::worldmodel {

/// What an object of the world model is. One object list per class.
enum class ObjectClass : std::uint8_t { kVictim, kHazmat };
inline constexpr std::size_t kObjectClasses = 2;
inline constexpr std::string_view objectClassName(ObjectClass c) {
  return c == ObjectClass::kVictim ? "victim" : "hazmat";
}

/// The sensor a hypothesis came from.
enum class Sensor : std::uint8_t { kVisual, kThermal };
inline constexpr std::size_t kSensors = 2;
inline constexpr std::string_view sensorName(Sensor s) {
  return s == Sensor::kVisual ? "visual" : "thermal";
}

}  // namespace usard::worldmodel
