// Built as C++17: the ROS1 message headers do not compile as C++20.

#include "usard/hal/replay/bag_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>

#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/query.h>
#include <rosbag/view.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/JointState.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/MagneticField.h>
#include <std_msgs/String.h>
#include <nlohmann/json.hpp>

#include "ros_wire_check.hpp"
#include "sample_info_msg.hpp"

namespace usard::hal::replay {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
constexpr const char* kFormat = "usard-recording-1";

ros::Time rosTime(std::int64_t ns) {
  ros::Time t;
  t.fromNSec(static_cast<std::uint64_t>(ns));
  return t;
}

std::int64_t nanosOf(const ros::Time& t) {
  return static_cast<std::int64_t>(t.toNSec());
}

std::string_view rosType(SensorClass sensor) {
  switch (sensor) {
    case SensorClass::kLaser: return "sensor_msgs/LaserScan";
    case SensorClass::kImu: return "sensor_msgs/Imu";
    case SensorClass::kWheelEncoders: return "sensor_msgs/JointState";
    default: return "sensor_msgs/Image";
  }
}

/// The topic's directory: "/laser0/scan" -> "/laser0".
std::string topicPrefix(const std::string& topic) {
  const auto slash = topic.rfind('/');
  return slash == std::string::npos ? std::string() : topic.substr(0, slash);
}

/// rosbag::Bag's constructor and open() go through pluginlib's class
/// loader (for the encryptor plugin), which is not thread-safe: two device
/// threads opening their bags at once crash or fail. Every Bag is made,
/// opened, closed and destroyed under this lock; reading runs unlocked.
std::mutex& bagLifecycle() {
  static std::mutex m;
  return m;
}

Status openBag(rosbag::Bag& bag, const std::string& path, rosbag::bagmode::BagMode mode);

/// A Bag made and opened under the lifecycle lock; one that fails to open
/// is destroyed under it too. The caller holds `lock`.
Expected<std::unique_ptr<rosbag::Bag>> makeOpenBag(const std::string& path, rosbag::bagmode::BagMode mode,
                                                   const std::unique_lock<std::mutex>& lock) {
  (void)lock;
  std::unique_ptr<rosbag::Bag> bag;
  try {
    bag = std::make_unique<rosbag::Bag>();
  } catch (const std::exception& e) {
    return fail(Error::internal(std::string("rosbag: ") + e.what()));
  }
  if (auto ok = openBag(*bag, path, mode); !ok) {
    try {
      bag.reset();
    } catch (...) {  // NOLINT(bugprone-empty-catch): the open's error is the one to report
    }
    return fail(ok.error());
  }
  return bag;
}

template <typename F>
Status guarded(const std::string& what, F&& f) {
  try {
    f();
    return {};
  } catch (const std::exception& e) {
    return fail(Error::io(what + ": " + e.what()));
  }
}

/// Walks the bag's top-level records (header length, header fields, data
/// length) and checks that each lies inside the file, before rosbag, which
/// trusts the lengths it reads, sees it.
Status checkRecordStructure(const std::string& path) {
  // rosbag closes a chunk at 768 KiB; one 4K RGB image is 25 MB.
  constexpr std::uint32_t kMaxChunkBytes = 256U << 20U;
  std::ifstream f(path, std::ios::binary);
  f.seekg(0, std::ios::end);
  const auto size = static_cast<std::uint64_t>(f.tellg());
  constexpr std::uint64_t kMagic = 13;  // "#ROSBAG V2.0\n"
  std::uint64_t pos = kMagic;
  auto u32At = [&](std::uint64_t at, std::uint32_t& v) {
    unsigned char b[4];
    f.seekg(static_cast<std::streamoff>(at));
    if (!f.read(reinterpret_cast<char*>(b), 4)) return false;
    v = static_cast<std::uint32_t>(b[0] | (b[1] << 8U) | (b[2] << 16U) | (static_cast<std::uint32_t>(b[3]) << 24U));
    return true;
  };
  auto damaged = [&](const std::string& what) {
    return fail(Error::protocol(path + " is cut short or damaged: " + what + " at byte " + std::to_string(pos) +
                                " of " + std::to_string(size) + "; if the recording was cut short, `rosbag reindex " +
                                path + "` restores what it holds"));
  };
  std::uint64_t records = 0;
  while (pos < size) {
    std::uint32_t header_len = 0, data_len = 0;
    if (size - pos < 4 || !u32At(pos, header_len)) return damaged("a record header length past the end");
    if (header_len > size - pos - 4) return damaged("a record header of " + std::to_string(header_len) + " bytes");
    // The header's fields: each a length and "name=value" inside the header.
    std::uint64_t field = pos + 4;
    const std::uint64_t header_end = pos + 4 + header_len;
    bool index_record = false;
    bool chunk_record = false;
    bool compressed = false;
    std::uint32_t index_count = 0;
    std::uint32_t chunk_size = 0;
    while (field < header_end) {
      std::uint32_t field_len = 0;
      if (header_end - field < 4 || !u32At(field, field_len) || field_len > header_end - field - 4) {
        return damaged("a record header field that overruns its header");
      }
      std::string name_value(std::min<std::uint32_t>(field_len, 16), '\0');
      f.seekg(static_cast<std::streamoff>(field + 4));
      f.read(name_value.data(), static_cast<std::streamsize>(std::min<std::uint32_t>(field_len, 16)));
      if (name_value.rfind("op=", 0) == 0 && field_len == 4) {
        index_record = name_value[3] == '\x04';
        chunk_record = name_value[3] == '\x05';
      }
      if (name_value.rfind("compression=", 0) == 0) compressed = name_value != "compression=none";
      if (name_value.rfind("size=", 0) == 0 && field_len == 9) {
        chunk_size = static_cast<std::uint32_t>(
            static_cast<unsigned char>(name_value[5]) | (static_cast<unsigned char>(name_value[6]) << 8U) |
            (static_cast<unsigned char>(name_value[7]) << 16U) |
            (static_cast<std::uint32_t>(static_cast<unsigned char>(name_value[8])) << 24U));
      }
      if (name_value.rfind("count=", 0) == 0 && field_len == 10) {
        index_count = static_cast<std::uint32_t>(
            static_cast<unsigned char>(name_value[6]) | (static_cast<unsigned char>(name_value[7]) << 8U) |
            (static_cast<unsigned char>(name_value[8]) << 16U) |
            (static_cast<std::uint32_t>(static_cast<unsigned char>(name_value[9])) << 24U));
      }
      field += 4 + field_len;
    }
    if (size - header_end < 4 || !u32At(header_end, data_len)) return damaged("a record data length past the end");
    // rosbag reads an index record's 12-byte entries by its count; some old
    // writers stated a larger data length (20 bytes an entry) than they wrote.
    if (index_record && static_cast<std::uint64_t>(index_count) * 12 <= data_len) data_len = index_count * 12;
    if (data_len > size - header_end - 4) return damaged("a record of " + std::to_string(data_len) + " data bytes");
    // rosbag allocates a compressed chunk's stated size before it inflates it.
    if (chunk_record && compressed && chunk_size > kMaxChunkBytes) {
      return damaged("a chunk that states " + std::to_string(chunk_size) + " bytes uncompressed (usard takes at most " +
                     std::to_string(kMaxChunkBytes) + ")");
    }
    pos = header_end + 4 + data_len;
    ++records;
  }
  if (records == 0) return damaged("no records");
  return {};
}

Status openBag(rosbag::Bag& bag, const std::string& path, rosbag::bagmode::BagMode mode) {
  const bool reading = mode == rosbag::bagmode::Read;
  std::error_code ec;
  if (reading && !std::filesystem::is_regular_file(path, ec)) {
    return fail(Error::unavailable("cannot open bag " + path + ": no such file"));
  }
  if (reading) {
    std::ifstream f(path, std::ios::binary);
    std::string magic(9, '\0');
    f.read(magic.data(), static_cast<std::streamsize>(magic.size()));
    if (!f || magic != "#ROSBAG V") {
      return fail(Error::protocol(path + " is not a readable ROS1 bag (no #ROSBAG line)"));
    }
    std::string version(4, '\0');
    f.read(version.data(), 4);
    if (!f || version != "2.0\n") {
      return fail(Error::protocol(path + " is a ROS bag of a version other than 2.0, which usard does not read"));
    }
    f.close();
    if (auto ok = checkRecordStructure(path); !ok) return ok;
  }
  try {
    bag.open(path, mode);
    return {};
  } catch (const rosbag::BagUnindexedException&) {
    return fail(Error::protocol(path + " has no index (was the recording cut short?); `rosbag reindex " + path +
                                "` (Debian: python3-rosbag) restores what it holds"));
  } catch (const rosbag::BagFormatException& e) {
    return fail(Error::protocol(path + " is not a readable ROS1 bag: " + e.what()));
  } catch (const rosbag::BagIOException& e) {
    if (!reading) return fail(Error::io("cannot create bag " + path + ": " + e.what()));
    return fail(Error::protocol(path + " is cut short or damaged (" + e.what() +
                                "); if the recording was cut short, `rosbag reindex " + path +
                                "` restores what it holds"));
  } catch (const std::exception& e) {
    return fail(Error::unavailable("cannot open bag " + path + ": " + e.what()));
  }
}

}  // namespace

std::string_view sensorClassName(SensorClass sensor) noexcept {
  switch (sensor) {
    case SensorClass::kLaser: return "laser";
    case SensorClass::kVisualCamera: return "visual camera";
    case SensorClass::kThermalCamera: return "thermal camera";
    case SensorClass::kImu: return "IMU";
    case SensorClass::kWheelEncoders: return "wheel encoders";
  }
  return "sensor";
}

std::string dataTopic(SensorClass sensor, std::string_view device) {
  const std::string base = "/" + std::string(device);
  switch (sensor) {
    case SensorClass::kLaser: return base + "/scan";
    case SensorClass::kImu: return base + "/imu";
    case SensorClass::kWheelEncoders: return base + "/joint_states";
    default: return base + "/image_raw";
  }
}

std::string magneticFieldTopic(std::string_view device) {
  return "/" + std::string(device) + "/magnetic_field";
}

std::string sampleInfoTopic(std::string_view device) {
  return "/" + std::string(device) + "/sample_info";
}

// ---------------------------------------------------------------- writer

struct BagWriter::Impl {
  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {
    std::lock_guard lock(bagLifecycle());
    try {
      bag.reset();
    } catch (...) {  // NOLINT(bugprone-empty-catch): a destructor; close() reported what it could
    }
  }

  std::unique_ptr<rosbag::Bag> bag;
  std::string path;
  RecordingHeader header;
  std::uint64_t samples{0};
  bool open{false};

  Expected<ros::Time> stampOf(const SampleHeader& h) const {
    const std::int64_t ns = toNanos(h.sample_time) + header.clock_offset_ns;
    if (ns < 1 || ns >= (std::int64_t{1} << 32) * 1'000'000'000LL) {
      return fail(Error::invalidArgument("sample time " + std::to_string(toNanos(h.sample_time)) +
                                         " ns is outside what a bag can hold"));
    }
    return rosTime(ns);
  }

  std_msgs::Header rosHeader(const SampleHeader& h, const ros::Time& stamp) const {
    std_msgs::Header out;
    out.seq = static_cast<std::uint32_t>(h.sequence);
    out.stamp = stamp;
    out.frame_id = std::string(h.device.view());
    return out;
  }

  usard_msgs::SampleInfo info(const SampleHeader& h, const ros::Time& stamp, std::vector<double> exact) const {
    usard_msgs::SampleInfo out;
    out.header = rosHeader(h, stamp);
    out.device_time_ns = h.device_time_ns;
    out.sequence = h.sequence;
    out.error_count = h.error_count;
    out.drop_count = h.drop_count;
    out.exact = std::move(exact);
    return out;
  }

  template <typename Msg>
  Status writeSample(const std::string& topic, const SampleHeader& h, const ros::Time& stamp, const Msg& msg,
                     std::vector<double> exact) {
    if (!open) return fail(Error::invalidArgument(path + " is closed"));
    const std::string device(h.device.view());
    auto ok = guarded("writing " + path, [&] {
      bag->write(topic, stamp, msg);
      bag->write(sampleInfoTopic(device), stamp, info(h, stamp, std::move(exact)));
    });
    if (ok) ++samples;
    return ok;
  }
};

BagWriter::BagWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
BagWriter::~BagWriter() {
  (void)close();
}

Expected<std::unique_ptr<BagWriter>> BagWriter::create(const std::string& path, const RecordingHeader& header,
                                                       BagCompression compression) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->header = header;
  {
    std::unique_lock lock(bagLifecycle());
    auto bag = makeOpenBag(path, rosbag::bagmode::Write, lock);
    if (!bag) return fail(bag.error());
    impl->bag = std::move(*bag);
  }
  impl->open = true;
  switch (compression) {
    case BagCompression::kNone: impl->bag->setCompression(rosbag::compression::Uncompressed); break;
    case BagCompression::kLz4: impl->bag->setCompression(rosbag::compression::LZ4); break;
    case BagCompression::kBz2: impl->bag->setCompression(rosbag::compression::BZ2); break;
  }
  std_msgs::String about;
  about.data = nlohmann::json{{"format", kFormat},
                              {"clock_offset_ns", header.clock_offset_ns},
                              {"start_ns", header.start_ns},
                              {"simulated", header.simulated},
                              {"description", header.description}}
                   .dump();
  const ros::Time at = rosTime(std::max<std::int64_t>(header.clock_offset_ns + header.start_ns, 1));
  if (auto ok = guarded("writing " + path, [&] { impl->bag->write(kRecordingTopic, at, about); }); !ok) {
    return fail(ok.error());
  }
  return std::unique_ptr<BagWriter>(new BagWriter(std::move(impl)));
}

Status BagWriter::write(const LaserScan& s) {
  auto stamp = impl_->stampOf(s.header);
  if (!stamp) return fail(stamp.error());
  const std::uint32_t n = std::min<std::uint32_t>(s.beam_count, LaserScan::kMaxBeams);
  sensor_msgs::LaserScan m;
  m.header = impl_->rosHeader(s.header, *stamp);
  m.angle_min = s.angle_min_rad;
  m.angle_increment = s.angle_increment_rad;
  m.angle_max = s.angle_min_rad + s.angle_increment_rad * static_cast<float>(n > 0 ? n - 1 : 0);
  m.time_increment = s.time_increment_s;
  m.scan_time = s.scan_time_s;
  m.range_min = s.range_min_m;
  m.range_max = s.range_max_m;
  m.ranges.assign(s.ranges.begin(), s.ranges.begin() + n);
  // All-zero intensities mean the scanner gave none: leave them out, as ROS does.
  const bool has_intensity = std::any_of(s.intensities.begin(), s.intensities.begin() + n, [](float v) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    return bits != 0;
  });
  if (has_intensity) m.intensities.assign(s.intensities.begin(), s.intensities.begin() + n);
  return impl_->writeSample(dataTopic(SensorClass::kLaser, s.header.device.view()), s.header, *stamp, m, {});
}

Status BagWriter::write(const ImuSample& s) {
  auto stamp = impl_->stampOf(s.header);
  if (!stamp) return fail(stamp.error());
  const std::string_view device = s.header.device.view();
  sensor_msgs::Imu m;
  m.header = impl_->rosHeader(s.header, *stamp);
  m.orientation.w = s.orientation_wxyz[0];
  m.orientation.x = s.orientation_wxyz[1];
  m.orientation.y = s.orientation_wxyz[2];
  m.orientation.z = s.orientation_wxyz[3];
  if (!s.has_orientation) m.orientation_covariance[0] = -1.0;  // ROS: "no orientation"
  m.angular_velocity.x = s.angular_velocity_rad_s[0];
  m.angular_velocity.y = s.angular_velocity_rad_s[1];
  m.angular_velocity.z = s.angular_velocity_rad_s[2];
  m.linear_acceleration.x = s.linear_acceleration_m_s2[0];
  m.linear_acceleration.y = s.linear_acceleration_m_s2[1];
  m.linear_acceleration.z = s.linear_acceleration_m_s2[2];
  std::vector<double> exact;
  if (s.has_magnetic_field) {
    sensor_msgs::MagneticField f;
    f.header = m.header;
    f.magnetic_field.x = s.magnetic_field_ut[0] * 1e-6;
    f.magnetic_field.y = s.magnetic_field_ut[1] * 1e-6;
    f.magnetic_field.z = s.magnetic_field_ut[2] * 1e-6;
    if (auto ok = guarded("writing " + impl_->path, [&] { impl_->bag->write(magneticFieldTopic(device), *stamp, f); });
        !ok) {
      return ok;
    }
    exact.assign(s.magnetic_field_ut.begin(), s.magnetic_field_ut.end());
  }
  return impl_->writeSample(dataTopic(SensorClass::kImu, device), s.header, *stamp, m, std::move(exact));
}

Status BagWriter::write(const WheelEncoderSample& s, int ticks_per_revolution) {
  auto stamp = impl_->stampOf(s.header);
  if (!stamp) return fail(stamp.error());
  const double rad_per_tick = kTwoPi / std::max(1, ticks_per_revolution);
  sensor_msgs::JointState m;
  m.header = impl_->rosHeader(s.header, *stamp);
  m.name = {"left_wheel", "right_wheel"};
  m.position = {static_cast<double>(s.left_ticks) * rad_per_tick, static_cast<double>(s.right_ticks) * rad_per_tick};
  m.velocity = {s.left_ticks_per_s * rad_per_tick, s.right_ticks_per_s * rad_per_tick};
  std::vector<double> exact{static_cast<double>(s.left_ticks), static_cast<double>(s.right_ticks), s.left_ticks_per_s,
                            s.right_ticks_per_s};
  return impl_->writeSample(dataTopic(SensorClass::kWheelEncoders, s.header.device.view()), s.header, *stamp, m,
                            std::move(exact));
}

Status BagWriter::write(const FrameRef& f, const std::byte* pixels) {
  auto stamp = impl_->stampOf(f.header);
  if (!stamp) return fail(stamp.error());
  if (f.width <= 0 || f.height <= 0 || pixels == nullptr) return fail(Error::invalidArgument("an empty frame"));
  const auto row = static_cast<std::size_t>(f.width) * static_cast<std::size_t>(bytesPerPixel(f.format));
  sensor_msgs::Image m;
  m.header = impl_->rosHeader(f.header, *stamp);
  m.width = static_cast<std::uint32_t>(f.width);
  m.height = static_cast<std::uint32_t>(f.height);
  m.encoding = f.format == PixelFormat::kRgb8 ? "rgb8" : "mono16";
  m.is_bigendian = 0;  // both targets (x86-64, aarch64) are little-endian
  m.step = static_cast<std::uint32_t>(row);
  m.data.resize(row * static_cast<std::size_t>(f.height));
  for (std::int32_t y = 0; y < f.height; ++y) {
    std::memcpy(m.data.data() + row * static_cast<std::size_t>(y),
                pixels + static_cast<std::size_t>(f.stride_bytes) * static_cast<std::size_t>(y), row);
  }
  std::vector<double> exact{static_cast<double>(f.exposure_s), static_cast<double>(f.telemetry_frame_counter)};
  const SensorClass sensor = f.format == PixelFormat::kRgb8 ? SensorClass::kVisualCamera : SensorClass::kThermalCamera;
  return impl_->writeSample(dataTopic(sensor, f.header.device.view()), f.header, *stamp, m, std::move(exact));
}

Status BagWriter::close() {
  if (!impl_ || !impl_->open) return {};
  impl_->open = false;
  std::lock_guard lock(bagLifecycle());
  return guarded("closing " + impl_->path, [&] { impl_->bag->close(); });
}

std::uint64_t BagWriter::samplesWritten() const noexcept {
  return impl_->samples;
}

std::uint64_t BagWriter::bytesWritten() const noexcept {
  return impl_->open ? impl_->bag->getSize() : 0;
}

// ---------------------------------------------------------------- summary

namespace {

Expected<BagSummary> summarize(rosbag::Bag& bag, const std::string& path) {
  BagSummary out;
  try {
    rosbag::View all(bag);
    std::map<std::string, std::string> types;
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types[c->topic] = c->datatype;
    for (const auto& [topic, type] : types) {
      rosbag::View one(bag, rosbag::TopicQuery(topic));
      out.topics.push_back({topic, type, one.size()});
    }
    if (all.size() > 0) {
      out.begin_ns = nanosOf(all.getBeginTime());
      out.end_ns = nanosOf(all.getEndTime());
    }
    if (types.count(kRecordingTopic) != 0) {
      rosbag::View about(bag, rosbag::TopicQuery(kRecordingTopic));
      std::vector<std::uint8_t> scratch;
      for (const rosbag::MessageInstance& m : about) {
        auto s = wire::instantiate<std_msgs::String>(m, scratch);
        if (!s) break;
        const auto j = nlohmann::json::parse(s->data, nullptr, false);
        if (j.is_discarded() || !j.is_object() || j.value("format", "") != kFormat) {
          return fail(Error::protocol(path + ": " + kRecordingTopic + " is not a " + kFormat + " header"));
        }
        RecordingHeader h;
        h.clock_offset_ns = j.value("clock_offset_ns", std::int64_t{0});
        h.start_ns = j.value("start_ns", std::int64_t{0});
        h.simulated = j.value("simulated", false);
        h.description = j.value("description", "");
        out.recording = h;
        break;
      }
    }
  } catch (const std::exception& e) {
    return fail(Error::protocol(path + ": " + e.what()));
  }
  if (out.recording) {
    out.replay_offset_ns = out.recording->clock_offset_ns + out.recording->start_ns;
  } else {
    out.replay_offset_ns = (out.begin_ns / 1'000'000'000LL - 1) * 1'000'000'000LL;
  }
  return out;
}

}  // namespace

Expected<BagSummary> summarizeBag(const std::string& path) {
  std::lock_guard lock(bagLifecycle());
  try {
    rosbag::Bag bag;
    if (auto ok = openBag(bag, path, rosbag::bagmode::Read); !ok) return fail(ok.error());
    return summarize(bag, path);
  } catch (const std::exception& e) {
    return fail(Error::protocol(path + ": " + e.what()));
  }
}

// ---------------------------------------------------------------- reader

struct BagReader::Impl {
  std::unique_ptr<rosbag::Bag> bag;
  std::string path;
  Selection selection;
  BagSummary summary;
  std::string topic;
  std::string info_topic;  ///< empty for a bag usard did not write
  std::string note;
  std::uint64_t messages{0};
  std::uint64_t index{0};
  std::unique_ptr<rosbag::View> data_view;
  std::unique_ptr<rosbag::View> info_view;
  rosbag::View::iterator data_it;
  rosbag::View::iterator info_it;
  std::vector<std::uint8_t> wire_scratch;  ///< one message's bytes, checked before they are parsed

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {
    std::lock_guard lock(bagLifecycle());
    try {
      data_it = {};
      info_it = {};
      data_view.reset();
      info_view.reset();
      bag.reset();
    } catch (...) {  // NOLINT(bugprone-empty-catch): nothing to report from a destructor
    }
  }

  std::string where() const { return path + " " + topic + " message " + std::to_string(index); }

  /// Fills the common header from the message's stamp and, in a usard
  /// recording, its sample_info; `exact` gets the info's exact values.
  template <typename RosMsg>
  Expected<bool> advance(boost::shared_ptr<RosMsg>& msg, SampleHeader& header, std::vector<double>& exact) {
    try {
      if (!data_view || data_it == data_view->end()) return false;
      msg = wire::instantiate<RosMsg>(*data_it, wire_scratch);
      if (!msg) return fail(Error::protocol(where() + " is not a " + std::string(rosType(selection.sensor))));
      std::int64_t stamp = nanosOf(msg->header.stamp);
      if (stamp == 0) stamp = nanosOf(data_it->getTime());  // some drivers leave it unset
      header = SampleHeader{};
      header.device = DeviceId::fromString(selection.device_id);
      header.sample_time = timeFromNanos(stamp - summary.replay_offset_ns);
      header.device_time_ns = stamp;
      header.sequence = index;
      exact.clear();
      if (info_view) {
        if (info_it == info_view->end()) return fail(Error::protocol(where() + " has no " + info_topic + " entry"));
        auto info = wire::instantiate<usard_msgs::SampleInfo>(*info_it, wire_scratch);
        if (!info) return fail(Error::protocol(path + " " + info_topic + " is not a usard_msgs/SampleInfo"));
        if (info->header.stamp != msg->header.stamp || info->header.seq != msg->header.seq) {
          return fail(Error::protocol(where() + " and its " + info_topic + " entry are out of step"));
        }
        header.device_time_ns = info->device_time_ns;
        header.sequence = info->sequence;
        header.error_count = info->error_count;
        header.drop_count = info->drop_count;
        exact = info->exact;
        ++info_it;
      }
      ++data_it;
      ++index;
      return true;
    } catch (const std::exception& e) {
      return fail(Error::protocol(where() + ": " + e.what()));
    }
  }
};

BagReader::BagReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
BagReader::~BagReader() = default;

Expected<std::unique_ptr<BagReader>> BagReader::open(const std::string& path, const Selection& selection) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->selection = selection;
  std::unique_lock lock(bagLifecycle());
  auto bag = makeOpenBag(path, rosbag::bagmode::Read, lock);
  if (!bag) return fail(bag.error());
  impl->bag = std::move(*bag);
  auto summary = summarize(*impl->bag, path);
  lock.unlock();
  if (!summary) return fail(summary.error());
  impl->summary = std::move(*summary);

  const std::string type(rosType(selection.sensor));
  auto typeOf = [&](const std::string& topic) -> const BagTopic* {
    for (const auto& t : impl->summary.topics) {
      if (t.name == topic) return &t;
    }
    return nullptr;
  };
  if (!selection.topic.empty()) {
    const BagTopic* t = typeOf(selection.topic);
    if (t == nullptr) return fail(Error::config(path + " has no topic " + selection.topic));
    if (t->datatype != type) {
      return fail(Error::config(path + " " + selection.topic + " is " + t->datatype + ", not " + type));
    }
    impl->topic = selection.topic;
    impl->note = "topic " + selection.topic + " (configured)";
  } else if (const BagTopic* own = typeOf(dataTopic(selection.sensor, selection.device_id));
             own != nullptr && own->datatype == type) {
    impl->topic = own->name;
    impl->note = "topic " + own->name;
  } else {
    std::vector<std::string> candidates;
    for (const auto& t : impl->summary.topics) {
      if (t.datatype == type) candidates.push_back(t.name);
    }
    if (candidates.size() == 1) {
      impl->topic = candidates.front();
      impl->note = "topic " + impl->topic + " (the bag's only " + type + " topic)";
    } else if (candidates.empty()) {
      impl->note = "no " + type + " topic in " + path + ": this device replays nothing";
    } else {
      std::string names;
      for (const auto& c : candidates) names += (names.empty() ? "" : ", ") + c;
      return fail(Error::config(path + " has several " + type + " topics (" + names +
                                "); name one in the device's replay topic"));
    }
  }
  if (!impl->topic.empty()) {
    try {
      impl->data_view = std::make_unique<rosbag::View>(*impl->bag, rosbag::TopicQuery(impl->topic));
      impl->messages = impl->data_view->size();
      const std::string info = topicPrefix(impl->topic) + "/sample_info";
      if (impl->summary.recording && typeOf(info) != nullptr) {
        impl->info_topic = info;
        impl->info_view = std::make_unique<rosbag::View>(*impl->bag, rosbag::TopicQuery(info));
        impl->info_it = impl->info_view->begin();
      }
      impl->data_it = impl->data_view->begin();
    } catch (const std::exception& e) {
      return fail(Error::protocol(path + " " + impl->topic + ": " + e.what()));
    }
  }
  return std::unique_ptr<BagReader>(new BagReader(std::move(impl)));
}

const std::string& BagReader::topic() const noexcept {
  return impl_->topic;
}
const std::string& BagReader::note() const noexcept {
  return impl_->note;
}
const BagSummary& BagReader::summary() const noexcept {
  return impl_->summary;
}
std::uint64_t BagReader::messageCount() const noexcept {
  return impl_->messages;
}

Expected<bool> BagReader::next(LaserScan& out) {
  boost::shared_ptr<sensor_msgs::LaserScan> m;
  std::vector<double> exact;
  auto got = impl_->advance(m, out.header, exact);
  if (!got || !*got) return got;
  if (m->ranges.size() > LaserScan::kMaxBeams) {
    return fail(Error::protocol(impl_->where() + " has " + std::to_string(m->ranges.size()) + " beams; usard takes " +
                                std::to_string(LaserScan::kMaxBeams)));
  }
  const std::size_t n = m->ranges.size();
  out.beam_count = static_cast<std::uint32_t>(n);
  out.angle_min_rad = m->angle_min;
  out.angle_increment_rad = m->angle_increment;
  out.time_increment_s = m->time_increment;
  out.scan_time_s = m->scan_time;
  out.range_min_m = m->range_min;
  out.range_max_m = m->range_max;
  out.ranges.fill(0.0F);
  out.intensities.fill(0.0F);
  std::copy(m->ranges.begin(), m->ranges.end(), out.ranges.begin());
  std::copy_n(m->intensities.begin(), std::min(n, m->intensities.size()), out.intensities.begin());
  if (!impl_->info_view) {
    // ROS leaves "no return" to each driver: 0, NaN, or outside the limits.
    // usard says +inf.
    for (std::size_t i = 0; i < n; ++i) {
      const float r = out.ranges[i];
      if (!(r >= m->range_min && r <= m->range_max)) out.ranges[i] = std::numeric_limits<float>::infinity();
    }
  }
  return true;
}

Expected<bool> BagReader::next(ImuSample& out) {
  boost::shared_ptr<sensor_msgs::Imu> m;
  std::vector<double> exact;
  auto got = impl_->advance(m, out.header, exact);
  if (!got || !*got) return got;
  out.orientation_wxyz = {m->orientation.w, m->orientation.x, m->orientation.y, m->orientation.z};
  out.has_orientation = m->orientation_covariance[0] != -1.0;
  out.angular_velocity_rad_s = {m->angular_velocity.x, m->angular_velocity.y, m->angular_velocity.z};
  out.linear_acceleration_m_s2 = {m->linear_acceleration.x, m->linear_acceleration.y, m->linear_acceleration.z};
  out.has_magnetic_field = exact.size() >= 3;
  out.magnetic_field_ut = {};
  if (out.has_magnetic_field) out.magnetic_field_ut = {exact[0], exact[1], exact[2]};
  return true;
}

Expected<bool> BagReader::next(WheelEncoderSample& out) {
  boost::shared_ptr<sensor_msgs::JointState> m;
  std::vector<double> exact;
  auto got = impl_->advance(m, out.header, exact);
  if (!got || !*got) return got;
  if (exact.size() >= 4) {
    out.left_ticks = static_cast<std::int64_t>(exact[0]);
    out.right_ticks = static_cast<std::int64_t>(exact[1]);
    out.left_ticks_per_s = exact[2];
    out.right_ticks_per_s = exact[3];
    return true;
  }
  if (m->position.size() < 2) return fail(Error::protocol(impl_->where() + " has fewer than two joint positions"));
  const double ticks_per_rad = std::max(1, impl_->selection.ticks_per_revolution) / kTwoPi;
  out.left_ticks = std::llround(m->position[0] * ticks_per_rad);
  out.right_ticks = std::llround(m->position[1] * ticks_per_rad);
  out.left_ticks_per_s = m->velocity.size() >= 2 ? m->velocity[0] * ticks_per_rad : 0.0;
  out.right_ticks_per_s = m->velocity.size() >= 2 ? m->velocity[1] * ticks_per_rad : 0.0;
  return true;
}

Expected<bool> BagReader::next(FrameRef& out, std::vector<std::byte>& pixels) {
  boost::shared_ptr<sensor_msgs::Image> m;
  std::vector<double> exact;
  auto got = impl_->advance(m, out.header, exact);
  if (!got || !*got) return got;
  const bool thermal = impl_->selection.sensor == SensorClass::kThermalCamera;
  const std::string& enc = m->encoding;
  int channels = 0;
  if (thermal && (enc == "mono16" || enc == "16UC1")) channels = 1;
  if (!thermal && (enc == "rgb8" || enc == "bgr8" || enc == "mono8")) channels = enc == "mono8" ? 1 : 3;
  if (channels == 0) {
    return fail(Error::protocol(impl_->where() + ": encoding " + enc + " is not one the " +
                                std::string(sensorClassName(impl_->selection.sensor)) + " takes"));
  }
  const std::size_t in_bpp = thermal ? 2 : static_cast<std::size_t>(channels);
  const std::size_t w = m->width, h = m->height;
  if (w == 0 || h == 0 || m->step < w * in_bpp || m->data.size() < static_cast<std::size_t>(m->step) * h) {
    return fail(Error::protocol(impl_->where() + ": a " + std::to_string(w) + "x" + std::to_string(h) +
                                " image with step " + std::to_string(m->step) + " and " +
                                std::to_string(m->data.size()) + " bytes"));
  }
  if (thermal && m->is_bigendian != 0) return fail(Error::protocol(impl_->where() + ": big-endian mono16"));
  out.width = static_cast<std::int32_t>(w);
  out.height = static_cast<std::int32_t>(h);
  out.format = thermal ? PixelFormat::kY16 : PixelFormat::kRgb8;
  out.stride_bytes = static_cast<std::int32_t>(w) * bytesPerPixel(out.format);
  out.exposure_s = exact.size() >= 2 ? static_cast<float>(exact[0]) : 0.0F;
  out.telemetry_frame_counter = exact.size() >= 2 ? static_cast<std::uint32_t>(exact[1]) : 0U;
  out.buffer = 0;
  const std::size_t out_row = static_cast<std::size_t>(out.stride_bytes);
  pixels.resize(out_row * h);
  for (std::size_t y = 0; y < h; ++y) {
    const auto* src = reinterpret_cast<const std::byte*>(m->data.data()) + static_cast<std::size_t>(m->step) * y;
    std::byte* dst = pixels.data() + out_row * y;
    if (thermal || enc == "rgb8") {
      std::memcpy(dst, src, out_row);
    } else if (enc == "bgr8") {
      for (std::size_t x = 0; x < w; ++x) {
        dst[3 * x] = src[3 * x + 2];
        dst[3 * x + 1] = src[3 * x + 1];
        dst[3 * x + 2] = src[3 * x];
      }
    } else {  // mono8
      for (std::size_t x = 0; x < w; ++x) dst[3 * x] = dst[3 * x + 1] = dst[3 * x + 2] = src[x];
    }
  }
  return true;
}

// ---------------------------------------------------------------- diff

namespace {
Expected<std::vector<std::string>> diffOpenBags(rosbag::Bag& a, rosbag::Bag& b, const std::string& a_path,
                                                const std::string& b_path);
}  // namespace

Expected<std::vector<std::string>> diffBags(const std::string& a_path, const std::string& b_path) {
  std::lock_guard lock(bagLifecycle());  // a tool's call: it may hold the lock throughout
  try {
    rosbag::Bag a, b;
    return diffOpenBags(a, b, a_path, b_path);
  } catch (const std::exception& e) {
    return fail(Error::protocol(std::string("rosbag: ") + e.what()));
  }
}

namespace {
Expected<std::vector<std::string>> diffOpenBags(rosbag::Bag& a, rosbag::Bag& b, const std::string& a_path,
                                                const std::string& b_path) {
  if (auto ok = openBag(a, a_path, rosbag::bagmode::Read); !ok) return fail(ok.error());
  if (auto ok = openBag(b, b_path, rosbag::bagmode::Read); !ok) return fail(ok.error());
  auto sa = summarize(a, a_path);
  if (!sa) return fail(sa.error());
  auto sb = summarize(b, b_path);
  if (!sb) return fail(sb.error());
  std::vector<std::string> out;
  std::map<std::string, std::pair<const BagTopic*, const BagTopic*>> topics;
  for (const auto& t : sa->topics) topics[t.name].first = &t;
  for (const auto& t : sb->topics) topics[t.name].second = &t;
  std::vector<std::uint8_t> bytes_a, bytes_b;
  for (const auto& [name, pair] : topics) {
    if (name == kRecordingTopic) continue;
    if (pair.first == nullptr || pair.second == nullptr) {
      out.push_back(name + ": only in " + (pair.first != nullptr ? a_path : b_path));
      continue;
    }
    if (pair.first->datatype != pair.second->datatype) {
      out.push_back(name + ": " + pair.first->datatype + " vs " + pair.second->datatype);
      continue;
    }
    try {
      rosbag::View va(a, rosbag::TopicQuery(name)), vb(b, rosbag::TopicQuery(name));
      auto ia = va.begin(), ib = vb.begin();
      std::uint64_t i = 0;
      for (; ia != va.end() && ib != vb.end(); ++ia, ++ib, ++i) {
        bytes_a.resize(ia->size());
        bytes_b.resize(ib->size());
        ros::serialization::OStream oa(bytes_a.data(), static_cast<std::uint32_t>(bytes_a.size()));
        ros::serialization::OStream ob(bytes_b.data(), static_cast<std::uint32_t>(bytes_b.size()));
        ia->write(oa);
        ib->write(ob);
        if (ia->getTime() != ib->getTime() || bytes_a != bytes_b) {
          out.push_back(name + ": message " + std::to_string(i) + " differs");
          break;
        }
      }
      if (out.empty() || out.back().rfind(name + ":", 0) != 0) {
        if (pair.first->messages != pair.second->messages) {
          out.push_back(name + ": " + std::to_string(pair.first->messages) + " vs " +
                        std::to_string(pair.second->messages) + " messages");
        }
      }
    } catch (const std::exception& e) {
      out.push_back(name + ": " + e.what());
    }
  }
  return out;
}
}  // namespace

}  // namespace usard::hal::replay
