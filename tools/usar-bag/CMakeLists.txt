add_executable(usar-bag main.cpp)
target_link_libraries(usar-bag PRIVATE usard::bag_file CLI11::CLI11 fmt::fmt)
usard_target_warnings(usar-bag)
