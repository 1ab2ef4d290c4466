#pragma once

// usard_msgs/SampleInfo, written by hand with the traits that genmsg would
// generate, so that rosbag stores its definition and standard tools can
// read it. C++17 only (see bag_file.hpp).
//
// MD5 per genmsg's rule over
//   "2176decaecbce78abc3b96ef049fabed header\nint64 device_time_ns\n"
//   "uint64 sequence\nuint64 error_count\nuint64 drop_count\nfloat64[] exact"

#include <cstdint>
#include <vector>

#include <ros/message_traits.h>
#include <ros/serialization.h>
#include <std_msgs/Header.h>

namespace usard_msgs {

struct SampleInfo {
  std_msgs::Header header;
  std::int64_t device_time_ns{0};
  std::uint64_t sequence{0};
  std::uint64_t error_count{0};
  std::uint64_t drop_count{0};
  std::vector<double> exact;
};

}  // namespace usard_msgs

namespace ros::message_traits {

template <>
struct IsFixedSize<usard_msgs::SampleInfo> : FalseType {};
template <>
struct IsMessage<usard_msgs::SampleInfo> : TrueType {};
template <>
struct HasHeader<usard_msgs::SampleInfo> : TrueType {};

template <>
struct MD5Sum<usard_msgs::SampleInfo> {
  static const char* value() { return "205d99fae9edce1e650e05f08ec962eb"; }
  static const char* value(const usard_msgs::SampleInfo&) { return value(); }
  static const std::uint64_t static_value1 = 0x205d99fae9edce1eULL;
  static const std::uint64_t static_value2 = 0x650e05f08ec962ebULL;
};

template <>
struct DataType<usard_msgs::SampleInfo> {
  static const char* value() { return "usard_msgs/SampleInfo"; }
  static const char* value(const usard_msgs::SampleInfo&) { return value(); }
};

template <>
struct Definition<usard_msgs::SampleInfo> {
  static const char* value() {
    return "# usard's bookkeeping for one sample of the device named in header.frame_id.\n"
           "# header.stamp and header.seq (its low 32 bits) equal the sample's own.\n"
           "Header header\n"
           "# the device's own clock, unwrapped, in its own epoch\n"
           "int64 device_time_ns\n"
           "uint64 sequence\n"
           "# the device's error and lost-sample counters when the sample was taken\n"
           "uint64 error_count\n"
           "uint64 drop_count\n"
           "# values the sensor_msgs type holds only rounded: IMU: magnetic field x y z [uT];\n"
           "# wheels: left and right ticks; cameras: exposure [s], telemetry frame counter\n"
           "float64[] exact\n"
           "\n"
           "================================================================================\n"
           "MSG: std_msgs/Header\n"
           "uint32 seq\n"
           "time stamp\n"
           "string frame_id\n";
  }
  static const char* value(const usard_msgs::SampleInfo&) { return value(); }
};

}  // namespace ros::message_traits

namespace ros::serialization {

template <>
struct Serializer<usard_msgs::SampleInfo> {
  template <typename Stream, typename T>
  inline static void allInOne(Stream& stream, T m) {
    stream.next(m.header);
    stream.next(m.device_time_ns);
    stream.next(m.sequence);
    stream.next(m.error_count);
    stream.next(m.drop_count);
    stream.next(m.exact);
  }
  ROS_DECLARE_ALLINONE_SERIALIZER
};

}  // namespace ros::serialization
