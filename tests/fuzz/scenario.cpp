// Fuzz target: a whole scenario file.
#include <cstdint>
#include <string>

#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/sim_world.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto result = usard::hal::sim::loadScenarioText(text, "fuzz.yaml");
  if (result) {
    // A scenario that validates must also build a world (briefly).
    (void)usard::hal::sim::SimWorld::fromScenario(*result, std::chrono::seconds(2));
  } else {
    for (const auto& issue : result.error()) (void)issue.format();
  }
  return 0;
}
