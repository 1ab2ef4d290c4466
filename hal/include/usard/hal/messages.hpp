#pragma once

// Typed sensor messages. Every backend of a sensor class, simulated or real,
// produces exactly these, so nothing downstream can tell them apart (the
// device id can). All fields are fixed-size: messages are copied into
// preallocated ring slots and never allocate.

#include <array>
#include <cstdint>
#include <cstring>
#include <string_view>

#include "usard/core/time.hpp"

namespace usard::hal {

/// A device's stable name from the config, e.g. "laser0".
struct DeviceId {
  static constexpr std::size_t kMaxLength = 31;
  std::array<char, kMaxLength + 1> name{};

  static DeviceId fromString(std::string_view s) noexcept {
    DeviceId id;
    const std::size_t n = s.size() < kMaxLength ? s.size() : kMaxLength;
    std::memcpy(id.name.data(), s.data(), n);
    return id;
  }
  std::string_view view() const noexcept { return {name.data(), std::strlen(name.data())}; }
};

/// Common to every sample.
struct SampleHeader {
  TimePoint sample_time{};         ///< when the sample was taken, on the daemon clock
  std::int64_t device_time_ns{0};  ///< the device's own timestamp, unwrapped, in its own epoch
  std::uint64_t sequence{0};       ///< per device, +1 per published sample
  DeviceId device{};
  std::uint64_t error_count{0};  ///< device errors so far (corrupt frames, timeouts, ...)
  std::uint64_t drop_count{0};   ///< samples the device or the ring lost so far
};

/// One laser sweep, as ROS sensor_msgs/LaserScan lays it out.
struct LaserScan {
  static constexpr std::size_t kMaxBeams = 1440;  // UTM-30LX/UST-20LX: 1081
  SampleHeader header;
  float angle_min_rad{0};
  float angle_increment_rad{0};
  float time_increment_s{0};  ///< between beams
  float scan_time_s{0};       ///< between sweeps
  float range_min_m{0};
  float range_max_m{0};
  std::uint32_t beam_count{0};
  /// Metres; +inf for "no return" (glass, black surfaces, out of range).
  std::array<float, kMaxBeams> ranges{};
  std::array<float, kMaxBeams> intensities{};
};

/// Attitude, rates, accelerations and the magnetic field, from one IMU sample.
struct ImuSample {
  SampleHeader header;
  std::array<double, 4> orientation_wxyz{1, 0, 0, 0};  ///< body to world (ENU)
  std::array<double, 3> angular_velocity_rad_s{};
  std::array<double, 3> linear_acceleration_m_s2{};
  std::array<double, 3> magnetic_field_ut{};  ///< compass: body frame [µT]
  bool has_orientation{true};
  bool has_magnetic_field{true};
};

/// Cumulative encoder positions of both wheels.
struct WheelEncoderSample {
  SampleHeader header;
  std::int64_t left_ticks{0};
  std::int64_t right_ticks{0};
  double left_ticks_per_s{0};
  double right_ticks_per_s{0};
};

enum class PixelFormat : std::uint8_t {
  kRgb8,  ///< 3 bytes per pixel
  kY16,   ///< 16-bit; thermal: centi-kelvin (TLinear)
};

inline constexpr int bytesPerPixel(PixelFormat f) {
  return f == PixelFormat::kRgb8 ? 3 : 2;
}

/// An image whose pixels live in a frame pool buffer (see FrameExchange).
/// Trivially copyable, so it can travel through a keep-newest ring.
struct FrameRef {
  SampleHeader header;
  std::uint32_t buffer{0};  ///< pool buffer index
  std::int32_t width{0};
  std::int32_t height{0};
  std::int32_t stride_bytes{0};
  PixelFormat format{PixelFormat::kRgb8};
  float exposure_s{0};                       ///< visual: exposure time, 0 when unknown
  std::uint32_t telemetry_frame_counter{0};  ///< thermal: Lepton telemetry counter
};

/// The thermal camera's hot spots in one frame, from the detection stage.
struct ThermalHotspot {
  float centroid_x_px{0};
  float centroid_y_px{0};
  float area_px{0};
  float mean_celsius{0};
  float max_celsius{0};
};

/// A person (upper body or whole) found by the visual camera's HOG detector:
/// its window in image pixels, after non-maximum suppression.
struct PersonDetection {
  float x_px{0};
  float y_px{0};
  float width_px{0};
  float height_px{0};
  float score{0};  ///< the SVM's margin
  /// The model's Platt-calibrated probability, or -1 for an uncalibrated
  /// model (OpenCV's built-in ones).
  float probability{-1};
};

/// What the detection stage found in one frame.
struct DetectionBatch {
  static constexpr std::size_t kMaxHotspots = 16;
  static constexpr std::size_t kMaxPeople = 16;
  SampleHeader header;  ///< the analysed frame's header; sample_time orders the batch
  enum class Source : std::uint8_t { kVisual, kThermal } source{Source::kVisual};
  float processing_time_s{0};
  std::uint32_t hotspot_count{0};  ///< total found; the first kMaxHotspots are below
  std::array<ThermalHotspot, kMaxHotspots> hotspots{};
  std::uint32_t person_count{0};  ///< total found; the best kMaxPeople by score are below
  std::array<PersonDetection, kMaxPeople> people{};
};

}  // namespace usard::hal
