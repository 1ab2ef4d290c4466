add_executable(usar-eval main.cpp)
target_link_libraries(usar-eval PRIVATE usard::offline_slam usard::tools_common CLI11::CLI11 fmt::fmt)
usard_target_warnings(usar-eval)
