#pragma once

// ROS1 bags (rosbag_storage, sensor_msgs types) for usard's recordings and
// for public datasets recorded as ROS1 bags.
//
// No ROS type appears in this header. The generated ROS1 message headers
// use std::allocator<void>::rebind, which C++20 removed, so only
// bag_file.cpp includes them, and that file is built as C++17.
//
// A usard recording holds, for device <id>:
//   /<id>/scan            sensor_msgs/LaserScan
//   /<id>/imu             sensor_msgs/Imu
//   /<id>/magnetic_field  sensor_msgs/MagneticField (tesla), when the sample has one
//   /<id>/joint_states    sensor_msgs/JointState ("left_wheel", "right_wheel"; radians)
//   /<id>/image_raw       sensor_msgs/Image (rgb8, or mono16 centi-kelvin)
//   /<id>/sample_info     usard_msgs/SampleInfo: the device time, sequence and
//                         error and drop counters, and the values that the
//                         sensor_msgs type holds only rounded (the field in µT,
//                         the wheel ticks), so that a replay is bit-exact.
//   /usard/recording      std_msgs/String (JSON): the clock offset and what was recorded.
// Every message's bag time and header stamp is the daemon's sample time plus
// the recording's clock offset.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/hal/messages.hpp"

namespace usard::hal::replay {

enum class SensorClass : std::uint8_t { kLaser, kVisualCamera, kThermalCamera, kImu, kWheelEncoders };

std::string_view sensorClassName(SensorClass sensor) noexcept;

/// The topic a device's samples go to in a usard recording.
std::string dataTopic(SensorClass sensor, std::string_view device);
std::string magneticFieldTopic(std::string_view device);
std::string sampleInfoTopic(std::string_view device);
inline constexpr const char* kRecordingTopic = "/usard/recording";

/// Sim time 0 is 2000-01-01T00:00:00Z in a recording, so that a simulated
/// mission's recording does not depend on when it was made.
inline constexpr std::int64_t kSimulatedEpochNs = 946'684'800'000'000'000LL;

/// What a usard recording says about itself.
struct RecordingHeader {
  std::int64_t clock_offset_ns{0};  ///< bag time = daemon time + this
  /// Daemon time when recording began; a replay starts there. 0 on the
  /// simulated clock, so a replay's sample times are the recorded ones.
  std::int64_t start_ns{0};
  bool simulated{false};
  std::string description;  ///< free text: the config, scenario and seed
};

enum class BagCompression : std::uint8_t { kNone, kLz4, kBz2 };

/// Writes a usard recording. Not real-time: it allocates and writes files;
/// the daemon's recorder thread owns it.
class BagWriter {
 public:
  static Expected<std::unique_ptr<BagWriter>> create(const std::string& path, const RecordingHeader& header,
                                                     BagCompression compression);
  ~BagWriter();
  BagWriter(const BagWriter&) = delete;
  BagWriter& operator=(const BagWriter&) = delete;

  Status write(const LaserScan& scan);
  Status write(const ImuSample& imu);
  /// `ticks_per_revolution` converts ticks to the radians JointState carries.
  Status write(const WheelEncoderSample& wheels, int ticks_per_revolution);
  /// `pixels`: frame.height rows of frame.stride_bytes each.
  Status write(const FrameRef& frame, const std::byte* pixels);
  /// Writes the index. A bag that is never closed (a crash) has none;
  /// `rosbag reindex` restores it.
  Status close();

  std::uint64_t samplesWritten() const noexcept;
  std::uint64_t bytesWritten() const noexcept;

  struct Impl;

 private:
  explicit BagWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct BagTopic {
  std::string name;
  std::string datatype;
  std::uint64_t messages{0};
};

/// What is in a bag (usar-bag info, and picking a device's topic).
struct BagSummary {
  std::vector<BagTopic> topics;
  std::int64_t begin_ns{0};  ///< first and last bag time
  std::int64_t end_ns{0};
  std::optional<RecordingHeader> recording;  ///< set for a usard recording
  /// replayed daemon time = bag time - this. A usard recording's clock
  /// offset plus its start; for other bags the first bag time rounded down
  /// to the second, less one second, since header stamps may lag bag times
  /// by a sweep or more.
  std::int64_t replay_offset_ns{0};
};

Expected<BagSummary> summarizeBag(const std::string& path);

/// Reads one device's samples from a bag, in bag order. Not real-time: the
/// replay backend's loader thread owns it.
class BagReader {
 public:
  struct Selection {
    SensorClass sensor{SensorClass::kLaser};
    std::string device_id;
    /// Empty: the device's topic in a usard recording, or else the bag's only
    /// topic of the class's sensor_msgs type. A topic named here must exist.
    std::string topic;
    int ticks_per_revolution{4096};  ///< wheels from a foreign bag: radians to ticks
  };

  static Expected<std::unique_ptr<BagReader>> open(const std::string& path, const Selection& selection);
  ~BagReader();
  BagReader(const BagReader&) = delete;
  BagReader& operator=(const BagReader&) = delete;

  /// The data topic read; empty when the bag holds nothing for this device.
  const std::string& topic() const noexcept;
  /// Why topic() is empty, or which topic was picked and how.
  const std::string& note() const noexcept;
  const BagSummary& summary() const noexcept;
  std::uint64_t messageCount() const noexcept;

  // Each next() fills the sample (header: sample_time, device_time_ns,
  // sequence, error_count, drop_count) and returns true, false at the end,
  // or an error for a message that cannot be read (a corrupt or cut bag);
  // what came before it stays valid.
  Expected<bool> next(LaserScan& out);
  Expected<bool> next(ImuSample& out);
  Expected<bool> next(WheelEncoderSample& out);
  /// Frame pixels go to `pixels`, rows back to back (stride = width * bpp).
  Expected<bool> next(FrameRef& out, std::vector<std::byte>& pixels);

  struct Impl;

 private:
  explicit BagReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Compares the samples of two bags message by message, serialised bytes
/// and bag times (every topic except /usard/recording). Empty when they
/// are the same; else what differs first, per topic.
Expected<std::vector<std::string>> diffBags(const std::string& a, const std::string& b);

}  // namespace usard::hal::replay
