# Fuzz targets for the parsers that take outside input. Each target is built
# twice: always as a replay test that runs its seed corpus (plain CTest, any
# compiler), and with USARD_BUILD_FUZZERS=ON (the fuzz preset, clang 14) as a
# libFuzzer binary. The fuzz preset compiles everything with
# -fsanitize=fuzzer-no-link, so the libraries a target calls give coverage
# feedback too, not only the target's own file.
if(USARD_BUILD_FUZZERS)
  add_custom_target(usard_fuzzers)
endif()

function(usard_add_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(replay_${name} ${name}.cpp replay_main.cpp)
  target_link_libraries(replay_${name} PRIVATE ${ARG_LIBS})
  usard_target_warnings(replay_${name})
  add_test(NAME fuzz_replay_${name} COMMAND replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS unit TIMEOUT 120)
  if(TARGET usard_unit_tests)
    add_dependencies(usard_unit_tests replay_${name})
  endif()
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
