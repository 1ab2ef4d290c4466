#pragma once

// Checks a ROS1 message's serialized bytes before roscpp deserializes them.
// roscpp sizes each array and string from its length field and only then
// finds the data short, so a corrupt length of 2^28 allocates gigabytes
// before it throws. Each walker below reads the lengths of one message type
// and checks that every array fits in the bytes that remain. C++17 only
// (see bag_file.hpp).

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <ros/message_traits.h>
#include <ros/serialization.h>
#include <rosbag/message_instance.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/JointState.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/MagneticField.h>
#include <std_msgs/String.h>

#include "sample_info_msg.hpp"

namespace usard::hal::replay::wire {

/// A read position over one message's bytes; each step throws
/// std::runtime_error naming the field whose length does not fit.
class Cursor {
 public:
  Cursor(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  void skip(std::size_t bytes, const char* field) {
    if (bytes > remaining()) short_of(bytes, field);
    pos_ += bytes;
  }
  std::uint32_t u32(const char* field) {
    if (remaining() < 4) short_of(4, field);
    const std::uint32_t v =
        static_cast<std::uint32_t>(data_[pos_]) | (static_cast<std::uint32_t>(data_[pos_ + 1]) << 8U) |
        (static_cast<std::uint32_t>(data_[pos_ + 2]) << 16U) | (static_cast<std::uint32_t>(data_[pos_ + 3]) << 24U);
    pos_ += 4;
    return v;
  }
  /// A length-prefixed array of fixed-size elements (a string is one of bytes).
  void array(std::size_t element_bytes, const char* field) {
    const std::uint64_t count = u32(field);
    skip_count(count, element_bytes, field);
  }
  /// string[]: each element at least its 4-byte length.
  void stringArray(const char* field) {
    const std::uint32_t count = u32(field);
    if (static_cast<std::uint64_t>(count) * 4 > remaining()) short_of(static_cast<std::uint64_t>(count) * 4, field);
    for (std::uint32_t i = 0; i < count; ++i) array(1, field);
  }
  void header() {
    skip(12, "header");  // seq, stamp
    array(1, "header.frame_id");
  }
  std::size_t remaining() const { return size_ - pos_; }

 private:
  void skip_count(std::uint64_t count, std::size_t element_bytes, const char* field) {
    const std::uint64_t bytes = count * element_bytes;  // count < 2^32, element_bytes <= 8: no overflow
    if (bytes > remaining()) short_of(bytes, field);
    pos_ += static_cast<std::size_t>(bytes);
  }
  [[noreturn]] void short_of(std::uint64_t bytes, const char* field) const {
    throw std::runtime_error(std::string("corrupt message: ") + field + " needs " + std::to_string(bytes) +
                             " bytes where " + std::to_string(remaining()) + " of the message's " +
                             std::to_string(size_) + " remain");
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_{0};
};

inline void check(Cursor& c, const sensor_msgs::LaserScan*) {
  c.header();
  c.skip(7 * 4, "scan geometry");
  c.array(4, "ranges");
  c.array(4, "intensities");
}
inline void check(Cursor& c, const sensor_msgs::Imu*) {
  c.header();
  c.skip((4 + 9 + 3 + 9 + 3 + 9) * 8, "IMU fields");
}
inline void check(Cursor& c, const sensor_msgs::MagneticField*) {
  c.header();
  c.skip((3 + 9) * 8, "magnetic field");
}
inline void check(Cursor& c, const sensor_msgs::JointState*) {
  c.header();
  c.stringArray("name");
  c.array(8, "position");
  c.array(8, "velocity");
  c.array(8, "effort");
}
inline void check(Cursor& c, const sensor_msgs::Image*) {
  c.header();
  c.skip(8, "height, width");
  c.array(1, "encoding");
  c.skip(5, "is_bigendian, step");
  c.array(1, "data");
}
inline void check(Cursor& c, const std_msgs::String*) {
  c.array(1, "data");
}
inline void check(Cursor& c, const usard_msgs::SampleInfo*) {
  c.header();
  c.skip(4 * 8, "sample counters");
  c.array(8, "exact");
}

/// What MessageInstance::instantiate<T>() does (null for another type),
/// with the lengths checked first. `scratch` holds the bytes; reuse it.
template <typename T>
boost::shared_ptr<T> instantiate(const rosbag::MessageInstance& m, std::vector<std::uint8_t>& scratch) {
  const char* md5 = ros::message_traits::MD5Sum<T>::value();
  if (m.getMD5Sum() != md5 && std::string(md5) != "*") return {};
  scratch.resize(m.size());
  ros::serialization::OStream out(scratch.data(), static_cast<std::uint32_t>(scratch.size()));
  m.write(out);
  Cursor cursor(scratch.data(), scratch.size());
  check(cursor, static_cast<const T*>(nullptr));
  auto msg = boost::make_shared<T>();
  ros::serialization::IStream in(scratch.data(), static_cast<std::uint32_t>(scratch.size()));
  ros::serialization::deserialize(in, *msg);
  return msg;
}

}  // namespace usard::hal::replay::wire
