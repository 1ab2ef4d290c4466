add_executable(usar-train-hog main.cpp)
target_link_libraries(usar-train-hog PRIVATE usard::detection usard::daemon usard::tools_common CLI11::CLI11 fmt::fmt
                      nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
                      opencv_ml)
usard_target_warnings(usar-train-hog)
