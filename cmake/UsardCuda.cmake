# The CUDA HOG engine is optional: USARD_CUDA=AUTO builds it where nvcc is
# found, ON requires it, OFF never builds it (the sanitizer presets, whose
# runtimes and CUDA's do not mix). Without it the engine factory falls back
# to the CPU and says why.
set(USARD_HAVE_CUDA OFF)
if(NOT USARD_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT CMAKE_CUDA_ARCHITECTURES)
      # Ampere (A100), Jetson Orin, Hopper (H100/H200), and PTX for newer ones.
      set(CMAKE_CUDA_ARCHITECTURES "80-real;87-real;90")
    endif()
    enable_language(CUDA)
    # The targets ask for C++20 (cxx_std_20 reaches CUDA sources too); CMake
    # 3.25 does not know the flag for nvcc 12 and later.
    if(NOT CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
      set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
      set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
    endif()
    find_package(CUDAToolkit REQUIRED)
    set(USARD_HAVE_CUDA ON)
    message(STATUS "usard: CUDA HOG engine built with ${CMAKE_CUDA_COMPILER} for ${CMAKE_CUDA_ARCHITECTURES}")
  elseif(USARD_CUDA STREQUAL "ON")
    message(FATAL_ERROR "USARD_CUDA=ON, but no CUDA compiler (nvcc) was found")
  endif()
endif()
if(NOT USARD_HAVE_CUDA)
  message(STATUS "usard: no CUDA HOG engine (USARD_CUDA=${USARD_CUDA}); the CPU engine only")
endif()
