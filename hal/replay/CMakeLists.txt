# hal/replay: ROS1 bags (record and replay) and the "replay" backends.

# rosbag_storage on Debian 12 ships a pkg-config file that names packages
# Debian does not have (pluginlib's ROS 2 build), so the libraries and the
# include folders its headers need are found one by one.
find_library(ROSBAG_STORAGE_LIBRARY rosbag_storage REQUIRED)
find_library(ROSCPP_SERIALIZATION_LIBRARY roscpp_serialization REQUIRED)
find_library(ROSTIME_LIBRARY rostime REQUIRED)
find_library(CPP_COMMON_LIBRARY cpp_common REQUIRED)
find_library(CONSOLE_BRIDGE_LIBRARY console_bridge REQUIRED)
find_path(ROSBAG_INCLUDE_DIR rosbag/bag.h REQUIRED)
find_path(SENSOR_MSGS_INCLUDE_DIR sensor_msgs/LaserScan.h REQUIRED)
set(USARD_ROS_SYSTEM_INCLUDES
  ${ROSBAG_INCLUDE_DIR} ${SENSOR_MSGS_INCLUDE_DIR}
  /usr/include/pluginlib /usr/include/class_loader /usr/include/rcpputils /usr/include/rcutils
  /usr/include/ament_index_cpp)

# The ROS1 message headers use std::allocator<void>::rebind, gone in C++20:
# bag_file.cpp, the only file that includes them, is C++17.
usard_add_library(bag_file
  SOURCES src/bag_file.cpp
  PUBLIC_DEPS usard::hal
  PRIVATE_DEPS nlohmann_json::nlohmann_json ${ROSBAG_STORAGE_LIBRARY} ${ROSCPP_SERIALIZATION_LIBRARY}
               ${ROSTIME_LIBRARY} ${CPP_COMMON_LIBRARY} ${CONSOLE_BRIDGE_LIBRARY} Boost::headers)
set_target_properties(usard_bag_file PROPERTIES CXX_STANDARD 17)
target_include_directories(usard_bag_file SYSTEM PRIVATE ${USARD_ROS_SYSTEM_INCLUDES})
usard_fuzz_coverage(src/bag_file.cpp)

usard_add_library(hal_replay
  SOURCES src/replay_backends.cpp
  PUBLIC_DEPS usard::hal usard::bag_file)
