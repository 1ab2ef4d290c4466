# CUDA is optional. Only the GPU detector target (a later stage) may use it;
# here we only find out whether nvcc exists so that target can be added.
include(CheckLanguage)
check_language(CUDA)
if(CMAKE_CUDA_COMPILER)
  set(USARD_HAVE_NVCC ON)
  message(STATUS "usard: nvcc found (${CMAKE_CUDA_COMPILER}); the CUDA detector backend can be built")
else()
  set(USARD_HAVE_NVCC OFF)
  message(STATUS "usard: nvcc not found; CPU-only build")
endif()
