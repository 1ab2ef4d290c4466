// Fuzz target: a robot description file (hal/robot_description.hpp).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "usard/hal/robot_description.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  // In a folder that does not exist: a relative calibration path names no file.
  const auto result = usard::hal::parseRobotDescription(text, "/nonexistent/fuzz/robot.yaml");
  if (result) {
    // A description that loads has cameras with a size and finite rays.
    for (const auto* camera : {&result->visual_camera, &result->thermal_camera}) {
      if (camera->model.width <= 0 || camera->model.height <= 0) std::abort();
      if (!camera->model.ray(0.5 * camera->model.width, 0.5 * camera->model.height).allFinite()) std::abort();
    }
  } else {
    for (const auto& issue : result.error()) (void)issue.format();
  }
  return 0;
}
