# Device emulators for the driver tests and for bench rehearsals without
# hardware: pure byte-stream models of each device, and a host that serves
# one in real time on a pseudo-terminal or a loopback TCP port.
add_library(usard_emulators
  src/emulator_host.cpp
  src/canopen_node.cpp
  src/scip_device.cpp
  src/xsens_device.cpp)
add_library(usard::emulators ALIAS usard_emulators)
target_include_directories(usard_emulators PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(usard_emulators PUBLIC usard::hal usard::drivers PRIVATE util)
usard_target_warnings(usard_emulators)

add_executable(usar-emulate usar_emulate.cpp)
target_link_libraries(usar-emulate PRIVATE usard::emulators)
usard_target_warnings(usar-emulate)
