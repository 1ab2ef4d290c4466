add_executable(usar-eval main.cpp detect.cpp faults.cpp missions.cpp plot.cpp run_usard.cpp victims.cpp)
target_link_libraries(usar-eval PRIVATE usard::offline_slam usard::simulated_log usard::tools_common usard::detection usard::daemon
                      CLI11::CLI11 fmt::fmt yaml-cpp nlohmann_json::nlohmann_json opencv_objdetect opencv_videoio
                      opencv_imgcodecs)
# usar-eval faults runs this build's usard on this checkout's scenarios by default.
target_compile_definitions(usar-eval PRIVATE USARD_BIN="$<TARGET_FILE:usard>" USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(usar-eval usard)
usard_target_warnings(usar-eval)
