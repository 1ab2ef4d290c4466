add_executable(usar-eval main.cpp detect.cpp)
target_link_libraries(usar-eval PRIVATE usard::offline_slam usard::tools_common usard::detection usard::daemon
                      CLI11::CLI11 fmt::fmt opencv_objdetect opencv_videoio opencv_imgcodecs)
usard_target_warnings(usar-eval)
