add_executable(usar-sim main.cpp)
target_link_libraries(usar-sim PRIVATE usard::hal_sim usard::simulated_log usard::tools_common CLI11::CLI11 fmt::fmt opencv_core opencv_imgproc opencv_imgcodecs opencv_objdetect)
usard_target_warnings(usar-sim)
