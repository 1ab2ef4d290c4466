# Fuzz targets for the parsers that take outside input. Each target is built
# twice: always as a replay test that runs its seed corpus (plain CTest, any
# compiler), and with USARD_BUILD_FUZZERS=ON (the asan preset, clang 14) as a
# libFuzzer binary. The parsers' own files carry libFuzzer's coverage
# instrumentation (usard_fuzz_coverage, cmake/UsardFuzz.cmake), so a target
# is steered by the branches of the code it feeds, not only its own file.
if(USARD_BUILD_FUZZERS)
  add_custom_target(usard_fuzzers)
endif()

function(usard_add_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(replay_${name} ${name}.cpp replay_main.cpp)
  target_link_libraries(replay_${name} PRIVATE ${ARG_LIBS})
  usard_target_warnings(replay_${name})
  add_test(NAME fuzz_replay_${name} COMMAND replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS "unit;no_threads" TIMEOUT 120)
  add_dependencies(usard_tests replay_${name})
  if(USARD_BUILD_FUZZERS)
    add_executable(fuzz_${name} ${name}.cpp)
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS})
    add_dependencies(usard_fuzzers fuzz_${name})
  endif()
endfunction()

usard_add_fuzz_target(status_request LIBS usard::daemon)
usard_add_fuzz_target(config LIBS usard::daemon)
usard_add_fuzz_target(scenario LIBS usard::hal_sim)
usard_add_fuzz_target(canopen LIBS usard::canopen_codec)
usard_add_fuzz_target(scip LIBS usard::drivers)
usard_add_fuzz_target(xbus LIBS usard::drivers)
usard_add_fuzz_target(carmen_log LIBS usard::slam)
usard_add_fuzz_target(lepton LIBS usard::drivers)
usard_add_fuzz_target(bag LIBS usard::bag_file)
usard_add_fuzz_target(camera_calibration LIBS usard::worldmodel)
usard_add_fuzz_target(robot_description LIBS usard::robot_description)
usard_add_fuzz_target(world_model_journal LIBS usard::daemon)
usard_add_fuzz_target(map_state LIBS usard::daemon)
