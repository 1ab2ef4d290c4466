add_executable(usar-slam main.cpp)
target_link_libraries(usar-slam PRIVATE usard::offline_slam usard::tools_common CLI11::CLI11 fmt::fmt)
usard_target_warnings(usar-slam)
