# daemon: process wiring. Threads, queues, status socket, persistence, systemd.
usard_add_library(daemon
  SOURCES
    src/app.cpp
    src/config.cpp
    src/daemon.cpp
    src/detection_log.cpp
    src/detection_stage.cpp
    src/device_runner.cpp
    src/fusion.cpp
    src/loop_closure_worker.cpp
    src/map_state.cpp
    src/map_export.cpp
    src/node_anchors.cpp
    src/notifier.cpp
    src/operator_requests.cpp
    src/persistence.cpp
    src/poi_report.cpp
    src/recorder.cpp
    src/status_protocol.cpp
    src/status_server.cpp
    src/task_pool.cpp
    src/world_model_feed.cpp
    src/world_model_journal.cpp
  PUBLIC_DEPS usard::hal usard::hal_sim usard::hal_replay usard::drivers usard::slam usard::worldmodel usard::detection
              usard::yaml_schema
              nlohmann_json::nlohmann_json
  PRIVATE_DEPS yaml-cpp spdlog::spdlog fmt::fmt CLI11::CLI11 Boost::headers PkgConfig::SYSTEMD
               opencv_core opencv_imgproc opencv_imgcodecs ${GEOTIFF_LIBRARY} TIFF::TIFF PROJ::proj)
target_include_directories(usard_daemon PRIVATE ${GEOTIFF_INCLUDE_DIR})
target_compile_definitions(usard_daemon PRIVATE USARD_VERSION="${PROJECT_VERSION}")
target_link_libraries(usard_daemon PUBLIC fmt::fmt)
usard_fuzz_coverage(src/config.cpp src/status_protocol.cpp src/world_model_journal.cpp src/map_state.cpp)

add_executable(usard main.cpp)
target_link_libraries(usard PRIVATE usard::daemon)
usard_target_warnings(usard)
