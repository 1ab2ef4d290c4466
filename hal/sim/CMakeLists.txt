usard_add_library(hal_sim
  SOURCES
    src/camera_models.cpp
    src/laser_caster.cpp
    src/renderer.cpp
    src/scenario.cpp
    src/scenario_generator.cpp
    src/scene.cpp
    src/sign_images.cpp
    src/truth.cpp
    src/sim_backends.cpp
    src/sim_world.cpp
  PUBLIC_DEPS usard::hal usard::robot_description usard::yaml_schema nlohmann_json::nlohmann_json
  PRIVATE_DEPS usard_canopen_codec opencv_core opencv_imgcodecs)

# The renderer's per-pixel loops: errno-free sqrt/floor lets them inline.
set_source_files_properties(src/renderer.cpp PROPERTIES COMPILE_OPTIONS "-O3;-fno-math-errno")
usard_fuzz_coverage(src/scenario.cpp src/sim_world.cpp)
