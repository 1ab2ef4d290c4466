#pragma once

// Typed sensor messages. Every backend of a sensor class, simulated or real,
// produces exactly these, so nothing downstream can tell them apart (the
// device id can). All fields are fixed-size: messages are copied into
// preallocated ring slots and never allocate.

#include <array>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string_view>

#include "usard/core/time.hpp"
#include "usard/core/worldmodel/object_class.hpp"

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

/// What a detection is a candidate for (the world model keeps one object
/// list per class).
using worldmodel::ObjectClass;

/// One candidate object in one camera frame, as a detector reports it.
struct Detection {
  enum class Kind : std::uint8_t {
    kPerson,   ///< the visual camera's HOG people detector (upper or full body)
    kHotspot,  ///< a body-temperature blob in the thermal image
    kSign,     ///< a hazmat sign (the hazmat detector)
  };
  ObjectClass object_class{ObjectClass::kVictim};
  Kind kind{Kind::kPerson};
  /// The box in image pixels (top-left corner, size); a hot spot's is its
  /// blob's bounding box. The centre is where the object is placed from: a
  /// hot spot's centroid, the box's centre otherwise.
  float x_px{0}, y_px{0}, width_px{0}, height_px{0};
  float center_x_px{0}, center_y_px{0};
  /// The detector's own score: the SVM margin, or a hot spot's peak °C.
  float score{0};
  /// P(object | detection), calibrated on validation data (Platt's sigmoid),
  /// or -1 where the detector is not calibrated (OpenCV's built-in models).
  float probability{-1};
  /// Each sensor's calibrated score for this object in [0, 1], for explicit
  /// fusion (the paper's Eq. 11, in the detector issue); NaN where that
  /// sensor gave none or its detector is not calibrated.
  float visual_score{std::numeric_limits<float>::quiet_NaN()};
  float thermal_score{std::numeric_limits<float>::quiet_NaN()};
  float laser_score{std::numeric_limits<float>::quiet_NaN()};
  /// Hot spots: the blob's size and temperatures, and the share of its
  /// border that is hotter than body temperature (the rim of a hot object).
  float area_px{0}, mean_celsius{0}, max_celsius{0};
  float hotter_border_share{0};
  /// Hazmat signs: the label the classifier gave and its share of the votes.
  std::array<char, 32> label{};
  float label_confidence{0};
};

/// What one detector found in one frame. Bounded: a frame with more than
/// kMaxDetections keeps the best ones and says how many it found.
struct DetectionBatch {
  static constexpr std::size_t kMaxDetections = 64;
  /// Stamped by the detection stage (its device is the stage); sample_time
  /// is the analysed frame's time and orders the batch.
  SampleHeader header;
  enum class Source : std::uint8_t { kVisual, kThermal } source{Source::kVisual};
  DeviceId camera{};                ///< the camera that took the frame
  std::uint64_t frame_sequence{0};  ///< that camera's sequence number of the frame
  std::int32_t image_width{0}, image_height{0};
  float processing_time_s{0};
  /// False when the detector failed on this frame: an empty batch then says
  /// nothing about what was in view (no negative evidence from it).
  bool analysed{true};
  std::uint32_t found{0};  ///< detections in the frame; the first `count` are below, best first
  std::uint32_t count{0};
  std::array<Detection, kMaxDetections> detections{};

  /// Detections found but not carried (the frame had too many).
  [[nodiscard]] std::uint32_t overflow() const noexcept { return found > count ? found - count : 0; }
};

}  // namespace usard::hal
