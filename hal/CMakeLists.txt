# hal: sensor interfaces, messages, the clock, publishers, and (hal/sim) the
# simulated backends.
usard_add_library(hal
  SOURCES
    src/clock.cpp
    src/device_health.cpp
    src/doorbell.cpp
    src/frame_exchange.cpp
    src/publisher.cpp
  PUBLIC_DEPS usard::core Threads::Threads)

# The robot description: every sensor's mount and model, for the daemon and
# the simulator (config/robot-description.yaml).
usard_add_library(robot_description
  SOURCES src/robot_description.cpp
  PUBLIC_DEPS usard::worldmodel usard::yaml_schema)
usard_fuzz_coverage(src/robot_description.cpp)

add_subdirectory(sim)
add_subdirectory(replay)
