# drivers: real device backends (Hokuyo SCIP 2.0, FLIR Lepton over UVC, V4L2
# camera, Xsens MTi, CANopen over SocketCAN). Each driver is split into a
# codec (bytes <-> messages, no I/O), a session state machine under the
# injected clock, and a transport; each registers its backend names with
# hal::BackendRegistry through registerDriverBackends().

# The CANopen codec on its own: the simulated wheel encoders speak CAN
# through it too, so the real decoder runs in every simulated mission.
add_library(usard_canopen_codec src/canopen/codec.cpp)
add_library(usard::canopen_codec ALIAS usard_canopen_codec)
target_include_directories(usard_canopen_codec PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(usard_canopen_codec PUBLIC usard::hal)
usard_target_warnings(usard_canopen_codec)
usard_fuzz_coverage(src/canopen/codec.cpp)

add_library(usard_drivers
  src/driver_backends.cpp
  src/hokuyo/scip_codec.cpp
  src/hokuyo/scip_session.cpp
  src/hokuyo/hokuyo_laser.cpp
  src/xsens/xbus_codec.cpp
  src/xsens/xsens_imu.cpp
  src/transport.cpp
  src/can/can_channel.cpp
  src/canopen/canopen_wheels.cpp
  src/frame_source.cpp
  src/opencv_capture.cpp
  src/lepton/lepton_codec.cpp
  src/lepton/lepton_camera.cpp
  src/lepton/lepton_sources.cpp
  src/v4l2/v4l2_camera.cpp)
add_library(usard::drivers ALIAS usard_drivers)
target_include_directories(usard_drivers PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
pkg_check_modules(LIBUVC REQUIRED IMPORTED_TARGET libuvc libusb-1.0)
target_link_libraries(usard_drivers PUBLIC usard::hal usard::canopen_codec
  PRIVATE PkgConfig::LIBUVC opencv_core opencv_imgproc opencv_videoio fmt::fmt)
usard_target_warnings(usard_drivers)
usard_fuzz_coverage(src/hokuyo/scip_codec.cpp src/xsens/xbus_codec.cpp src/lepton/lepton_codec.cpp)
