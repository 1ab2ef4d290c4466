# usard_fuzz_coverage(SOURCES...): these files parse outside input. In a
# build with USARD_BUILD_FUZZERS (the asan preset) they carry libFuzzer's
# coverage instrumentation, so the fuzz targets are steered through the
# parsers' branches. Only these files: the same build runs every test under
# ASan, and comparison tracing on all code would slow the missions down.
# Source properties are per directory: call it where the target is made.
function(usard_fuzz_coverage)
  if(USARD_BUILD_FUZZERS)
    set_property(SOURCE ${ARGN} APPEND PROPERTY COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
  endif()
endfunction()
