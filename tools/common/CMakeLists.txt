# Helpers shared by the command-line tools.
usard_add_library(tools_common
  SOURCES src/progress_bar.cpp src/mission_outputs.cpp
  PUBLIC_DEPS usard::slam
  PRIVATE_DEPS usard::daemon nlohmann_json::nlohmann_json)
