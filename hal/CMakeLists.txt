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

add_subdirectory(sim)
add_subdirectory(replay)
