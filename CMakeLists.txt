cmake_minimum_required(VERSION 3.25)

project(usard
  VERSION 0.1.0
  DESCRIPTION "World-model daemon for urban search-and-rescue robots"
  LANGUAGES CXX)

if(PROJECT_SOURCE_DIR STREQUAL PROJECT_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are not supported; use a preset: cmake --preset release")
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(GNUInstallDirs)
include(cmake/UsardWarnings.cmake)
include(cmake/UsardFuzz.cmake)

option(USARD_BUILD_TESTS "Build the test suite" ON)
option(USARD_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(USARD_WERROR "Treat warnings as errors" OFF)
set(USARD_CUDA "AUTO" CACHE STRING "The CUDA HOG engine: AUTO (built where nvcc is found), ON or OFF")
set_property(CACHE USARD_CUDA PROPERTY STRINGS AUTO ON OFF)
include(cmake/UsardCuda.cmake)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV 4.5 REQUIRED COMPONENTS core imgproc imgcodecs objdetect videoio ml)
find_package(tl-expected REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(TIFF REQUIRED)
# libgeotiff ships no CMake package on Debian 12.
find_path(GEOTIFF_INCLUDE_DIR geotiff/geotiff.h REQUIRED)
find_library(GEOTIFF_LIBRARY geotiff REQUIRED)
# PROJ: the UTM georeference of map.tif (an anchored map).
find_package(PROJ 9 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(drivers)
add_subdirectory(daemon)
add_subdirectory(tools)

if(USARD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(cmake/UsardInstall.cmake)
