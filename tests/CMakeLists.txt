find_package(GTest REQUIRED)
include(GoogleTest)

# Tests that need a running daemon run it as a separate process; they find
# the binaries and the shipped configs through these definitions.
set(USARD_TEST_DEFINITIONS
  USARD_BIN="$<TARGET_FILE:usard>"
  USARCTL_BIN="$<TARGET_FILE:usarctl>"
  USAR_BAG_BIN="$<TARGET_FILE:usar-bag>"
  USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Each CI stage builds only what it runs (tools/test):
#   usard_threaded_tests  the unit and stress tests of code that runs threads
#                         (the tsan stage),
#   usard_tests           every test and the programs the tests start (asan),
#   usard_fuzzers         the libFuzzer binaries (tests/fuzz, asan preset).
# A sanitizer tree registers no tests of the offline tools (usar-slam,
# usar-eval, usar-sim, usar-train-hog) or of the install layout: those run
# in the release stage, the tools' file parsers run under ASan in their fuzz
# targets, and building the tools cost the asan stage about 100 s.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  set(USARD_SANITIZER_TREE TRUE)
else()
  set(USARD_SANITIZER_TREE FALSE)
endif()
# A test labelled no_threads checks code that runs on one thread (core/
# algorithms and parsers): ThreadSanitizer has nothing to look at there, so
# the tsan stage neither builds nor runs it. Nor one labelled own_allocator:
# it replaces the global operator new, which clang's static TSan runtime
# defines too (the link fails); its code runs under TSan in other tests.
add_custom_target(usard_threaded_tests)
add_custom_target(usard_tests)
add_dependencies(usard_tests usard_threaded_tests usard usarctl usar-bag)
if(NOT USARD_SANITIZER_TREE)
  add_dependencies(usard_tests usar-sim usar-slam usar-eval usar-train-hog usar-emulate)
endif()

# usard_add_test(NAME SOURCES... LIBS... LABELS... [PCH header...]): every
# test precompiles GoogleTest and the heaviest headers its files share
# (test files were 44% of the build's compile time without them).
function(usard_add_test name)
  cmake_parse_arguments(ARG "RUN_SERIAL" "TIMEOUT" "SOURCES;LIBS;LABELS;PCH" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE ${USARD_TEST_DEFINITIONS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_precompile_headers(${name} PRIVATE <gtest/gtest.h> ${ARG_PCH})
  usard_target_warnings(${name})
  if(("unit" IN_LIST ARG_LABELS OR "stress" IN_LIST ARG_LABELS) AND NOT "no_threads" IN_LIST ARG_LABELS
     AND NOT "own_allocator" IN_LIST ARG_LABELS)
    add_dependencies(usard_threaded_tests ${name})
  else()
    add_dependencies(usard_tests ${name})
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  set(serial FALSE)
  if(ARG_RUN_SERIAL)
    set(serial TRUE)
  endif()
  gtest_discover_tests(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}" RUN_SERIAL ${serial}
                       DISCOVERY_TIMEOUT 30)
endfunction()

usard_add_test(unit_core LABELS unit
  SOURCES
    unit/spsc_ring_test.cpp
    unit/time_ordered_merge_test.cpp
    unit/rate_estimator_test.cpp
    unit/diff_drive_odometry_test.cpp
    unit/thermal_blobs_test.cpp
    unit/pure_pursuit_test.cpp
    unit/fault_schedule_test.cpp
    unit/device_clock_test.cpp
  LIBS usard::core)

# Core algorithms on one thread (core/ starts none).
usard_add_test(unit_slam LABELS unit no_threads
  SOURCES
    unit/slam_grid_test.cpp
    unit/slam_compact_grid_test.cpp
    unit/slam_matcher_test.cpp
    unit/slam_carmen_metrics_test.cpp
    unit/slam_timestamps_test.cpp
    unit/slam_loop_closure_test.cpp
    unit/slam_localization_test.cpp
    unit/robot_state_ekf_test.cpp
    unit/input_consistency_test.cpp
    unit/pose_history_test.cpp
  LIBS usard::slam)

# The world model's algorithms (core/worldmodel), on one thread.
usard_add_test(unit_worldmodel LABELS unit no_threads
  SOURCES
    unit/worldmodel_measurement_test.cpp
    unit/worldmodel_assignment_test.cpp
    unit/world_model_test.cpp
    unit/worldmodel_camera_test.cpp
    unit/worldmodel_hypothesis_test.cpp
    unit/worldmodel_calibration_test.cpp
    unit/worldmodel_grid_query_test.cpp
    unit/worldmodel_evaluation_test.cpp
    unit/worldmodel_triangulation_test.cpp
  LIBS usard::worldmodel opencv_calib3d)

usard_add_test(unit_hal LABELS unit
  SOURCES
    unit/frame_exchange_test.cpp
    unit/publisher_test.cpp
    unit/sim_backends_test.cpp
    unit/clock_test.cpp
    unit/scenario_test.cpp
    unit/scenario_generator_test.cpp
    unit/sim_scene_test.cpp
    unit/bag_file_test.cpp
    unit/replay_backend_test.cpp
    unit/robot_description_test.cpp
  LIBS usard::hal usard::hal_sim usard::hal_replay usard::robot_description)

usard_add_test(unit_drivers LABELS unit
  SOURCES unit/canopen_codec_test.cpp unit/scip_codec_test.cpp unit/hokuyo_driver_test.cpp
    unit/xbus_codec_test.cpp unit/xsens_driver_test.cpp unit/canopen_driver_test.cpp unit/camera_driver_test.cpp
  LIBS usard::canopen_codec usard::drivers usard::emulators opencv_core opencv_imgproc opencv_videoio)

usard_add_test(unit_detection LABELS unit
  SOURCES unit/hog_test.cpp unit/platt_test.cpp unit/hog_engine_test.cpp
  LIBS usard::detection opencv_objdetect opencv_videoio)

usard_add_test(unit_daemon LABELS unit
  SOURCES
    unit/config_test.cpp
    unit/status_protocol_test.cpp
    unit/persistence_test.cpp
    unit/fusion_test.cpp
    unit/map_export_test.cpp
    unit/loop_closure_worker_test.cpp
    unit/fusion_nees_test.cpp
    unit/task_pool_test.cpp
    unit/detection_stage_test.cpp
    unit/daemon_lifecycle_test.cpp
    unit/shared_snapshots_test.cpp
    unit/operator_verdict_test.cpp
    unit/detection_log_test.cpp
    unit/poi_report_test.cpp
    unit/world_model_journal_test.cpp
    unit/map_state_test.cpp
    unit/latency_histogram_test.cpp
  LIBS usard::daemon opencv_videoio)

# Its own binary: it replaces the global operator new. (Not under TSan:
# FusionTest and DaemonLifecycle run the fusion thread there.)
usard_add_test(unit_fusion_nomalloc LABELS unit own_allocator
  SOURCES unit/fusion_nomalloc_test.cpp
  LIBS usard::daemon)

usard_add_test(stress_rings LABELS stress TIMEOUT 600
  SOURCES stress/spsc_ring_stress_test.cpp
  LIBS usard::core)

add_library(usard_test_process STATIC functional/daemon_process.cpp)
target_include_directories(usard_test_process PUBLIC functional support)
target_link_libraries(usard_test_process PUBLIC usard::usarctl_client usard::core)
target_compile_definitions(usard_test_process PUBLIC ${USARD_TEST_DEFINITIONS})
usard_target_warnings(usard_test_process)

# The daemon's tests measure stream rates and queue overflows at speed 1, so
# they run alone: beside the CPU-bound render tests on a 2-core machine
# their device threads would be starved and the numbers would say nothing.
usard_add_test(functional_daemon LABELS functional TIMEOUT 300 RUN_SERIAL
  SOURCES
    functional/daemon_functional_test.cpp
    functional/driver_functional_test.cpp
    functional/status_socket_test.cpp
    functional/record_replay_test.cpp
    functional/mission_safety_test.cpp
    functional/crash_safety_test.cpp
  LIBS usard_test_process usard::slam usard::emulators usard::tools_common)

# The systemd unit must pass systemd-analyze verify.
add_test(NAME systemd_unit_verify
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd/verify-unit.sh
          ${PROJECT_BINARY_DIR}/systemd/usard.service $<TARGET_FILE:usard>)
set_tests_properties(systemd_unit_verify PROPERTIES LABELS functional TIMEOUT 120)

add_subdirectory(fuzz)

# The unit's hardening must not regress: exposure score at most 2.0.
add_test(NAME systemd_unit_security
  COMMAND ${PROJECT_SOURCE_DIR}/tools/systemd-security ${PROJECT_BINARY_DIR}/systemd/usard.service 2.0)
set_tests_properties(systemd_unit_security PROPERTIES LABELS functional TIMEOUT 120)

if(NOT USARD_SANITIZER_TREE)
  # cmake --install lays out the FHS tree: binaries, configs, unit, udev rules.
  add_test(NAME install_layout
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/check-install.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(install_layout PROPERTIES LABELS functional TIMEOUT 120)

  # Offline SLAM (tools/slam) by scan index and node id.
  usard_add_test(unit_offline_slam LABELS unit no_threads
    SOURCES unit/offline_slam_test.cpp
    LIBS usard::offline_slam usard::simulated_log)
  target_include_directories(unit_offline_slam PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit)

  # usar-slam and usar-eval on the real CARMEN snippet in ../shared/data.
  add_test(NAME slam_tools
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/functional/slam_tools_test.sh $<TARGET_FILE:usar-slam> $<TARGET_FILE:usar-eval>
            ${PROJECT_SOURCE_DIR}/../shared/data)
  set_tests_properties(slam_tools PROPERTIES LABELS functional TIMEOUT 120)

  # usar-sim generate and carmen, and usar-eval's generated-building suite on one building.
  add_test(NAME sim_tools
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/functional/sim_tools_test.sh $<TARGET_FILE:usar-sim> $<TARGET_FILE:usar-slam>
            $<TARGET_FILE:usar-eval>)
  set_tests_properties(sim_tools PROPERTIES LABELS functional TIMEOUT 180)

  # usar-eval victims on a hand-made mission with hand-computed figures.
  add_test(NAME eval_victims
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/functional/eval_victims_test.sh $<TARGET_FILE:usar-eval>)
  set_tests_properties(eval_victims PROPERTIES LABELS functional TIMEOUT 60)

  # usar-eval faults on one cell of the matrix: the tool writes its own
  # configs beside its runs, and must keep finding what they name.
  add_test(NAME fault_matrix_cell
    COMMAND usar-eval faults --usard $<TARGET_FILE:usard> --source ${PROJECT_SOURCE_DIR} --scenarios room
            --devices laser --modes off)
  set_tests_properties(fault_matrix_cell PROPERTIES LABELS functional TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "every cell within its bound")

  # usar-train-hog on real PETS frames with MOTChallenge boxes, and on a
  # usar-sim render. Its COST starts it first: it is the longest test outside
  # the serial daemon tests, and started last it ran alone.
  add_test(NAME train_hog
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/functional/train_hog_test.sh $<TARGET_FILE:usar-train-hog>
            ${PROJECT_SOURCE_DIR}/../shared/data $<TARGET_FILE:usar-sim> ${PROJECT_SOURCE_DIR}/config/scenarios)
  set_tests_properties(train_hog PROPERTIES LABELS functional TIMEOUT 300 COST 1000)
endif()
