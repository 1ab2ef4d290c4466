# Offline SLAM on recorded logs, shared by usar-slam and usar-eval.
find_package(ZLIB REQUIRED)
usard_add_library(offline_slam
  SOURCES src/offline_slam.cpp
  PUBLIC_DEPS usard::slam
  PRIVATE_DEPS ZLIB::ZLIB fmt::fmt)
target_sources(usard_offline_slam PRIVATE src/slam_cli.cpp)
target_link_libraries(usard_offline_slam PUBLIC CLI11::CLI11 nlohmann_json::nlohmann_json PRIVATE usard::daemon)

# CARMEN logs recorded in simulated buildings (usar-sim carmen, usar-eval
# slam --generated-suite).
usard_add_library(simulated_log
  SOURCES src/simulated_log.cpp
  PUBLIC_DEPS usard::offline_slam usard::hal_sim
  PRIVATE_DEPS fmt::fmt)
