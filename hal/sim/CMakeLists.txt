usard_add_library(hal_sim
  SOURCES
    src/scenario.cpp
    src/sim_backends.cpp
    src/sim_world.cpp
  PUBLIC_DEPS usard::hal usard::yaml_schema
  PRIVATE_DEPS usard_canopen_codec)
