// Fuzz target: a camera calibration file (ROS camera_info or OpenCV YAML).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "usard/core/worldmodel/camera_calibration.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto result = usard::worldmodel::parseCameraCalibration(text, "fuzz.yaml");
  if (result) {
    // A calibration that loads must give finite rays.
    if (!result->ray(0.5 * result->width, 0.5 * result->height).allFinite()) std::abort();
  } else {
    for (const auto& issue : result.error()) (void)issue.format();
  }
  return 0;
}
