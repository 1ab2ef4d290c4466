// Fuzz target: a file handed to the replay backend as a ROS1 bag (a usard
// recording or a public dataset). Each device class reads it as the
// replay's loader thread would.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "usard/hal/replay/bag_file.hpp"

using namespace usard::hal;
using namespace usard::hal::replay;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/usard-fuzz-bag-" + std::to_string(::getpid()) + ".bag";
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  (void)summarizeBag(path);
  for (SensorClass c : {SensorClass::kLaser, SensorClass::kImu, SensorClass::kWheelEncoders, SensorClass::kVisualCamera,
                        SensorClass::kThermalCamera}) {
    BagReader::Selection s;
    s.sensor = c;
    s.device_id = "laser0";
    auto reader = BagReader::open(path, s);
    if (!reader) continue;
    LaserScan scan;
    ImuSample imu;
    WheelEncoderSample wheels;
    FrameRef frame;
    std::vector<std::byte> pixels;
    for (int i = 0; i < 64; ++i) {
      usard::Expected<bool> got = false;
      switch (c) {
        case SensorClass::kLaser: got = (*reader)->next(scan); break;
        case SensorClass::kImu: got = (*reader)->next(imu); break;
        case SensorClass::kWheelEncoders: got = (*reader)->next(wheels); break;
        default: got = (*reader)->next(frame, pixels); break;
      }
      if (!got || !*got) break;
    }
  }
  std::remove(path.c_str());
  return 0;
}
