usard_add_library(usarctl_client
  SOURCES src/client.cpp src/format.cpp
  PUBLIC_DEPS nlohmann_json::nlohmann_json tl::expected
  PRIVATE_DEPS fmt::fmt)

add_executable(usarctl src/main.cpp)
target_link_libraries(usarctl PRIVATE usard::usarctl_client CLI11::CLI11)
target_compile_definitions(usarctl PRIVATE USARD_VERSION="${PROJECT_VERSION}")
usard_target_warnings(usarctl)
