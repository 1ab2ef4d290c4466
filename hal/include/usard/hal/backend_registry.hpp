#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::hal {

/// Maps backend names to factories, per sensor class. Filled explicitly at
/// start-up (hal::sim::registerSimBackends, drivers::registerDriverBackends),
/// never by static initialisers, so tests can build their own.
class BackendRegistry {
 public:
  template <typename Iface>
  using Factory =
      std::function<Expected<std::unique_ptr<Iface>>(const typename Iface::Options&, typename Iface::Publisher&)>;

  template <typename Iface>
  void add(const std::string& name, Factory<Iface> factory) {
    std::get<Map<Iface>>(maps_)[name] = std::move(factory);
  }

  template <typename Iface>
  Expected<std::unique_ptr<Iface>> create(const typename Iface::Options& options,
                                          typename Iface::Publisher& publisher) const {
    const auto& map = std::get<Map<Iface>>(maps_);
    const auto it = map.find(options.backend);
    if (it == map.end()) {
      std::string known;
      for (const auto& [name, factory] : map) known += (known.empty() ? "" : ", ") + name;
      return fail(Error::notSupported("backend '" + options.backend + "' for device '" + options.id +
                                      "' is not in this build (available: " + known + ")"));
    }
    return it->second(options, publisher);
  }

  template <typename Iface>
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& [name, factory] : std::get<Map<Iface>>(maps_)) out.push_back(name);
    return out;
  }

 private:
  template <typename Iface>
  using Map = std::map<std::string, Factory<Iface>>;
  std::tuple<Map<LaserScanner>, Map<VisualCamera>, Map<ThermalCamera>, Map<Imu>, Map<WheelEncoders>> maps_;
};

}  // namespace usard::hal
