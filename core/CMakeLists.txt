# core: algorithms only. No I/O, no threads.
usard_add_library(core
  SOURCES
    src/diff_drive_odometry.cpp
    src/pose.cpp
    src/pure_pursuit.cpp
    src/rate_estimator.cpp
    src/thermal_blobs.cpp
    src/time_ordered_merge.cpp
  PUBLIC_DEPS Eigen3::Eigen tl::expected)
