# core: algorithms only. No I/O, no threads.
usard_add_library(core
  SOURCES
    src/device_clock.cpp
    src/diff_drive_odometry.cpp
    src/fault_schedule.cpp
    src/pose.cpp
    src/pure_pursuit.cpp
    src/rate_estimator.cpp
    src/thermal_blobs.cpp
    src/time_ordered_merge.cpp
  PUBLIC_DEPS Eigen3::Eigen tl::expected)

# Schema-checked YAML reading (config and scenario files). Kept apart from
# usard_core so the algorithms do not pull in yaml-cpp.
add_library(usard_yaml_schema INTERFACE)
add_library(usard::yaml_schema ALIAS usard_yaml_schema)
target_include_directories(usard_yaml_schema INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(usard_yaml_schema INTERFACE yaml-cpp fmt::fmt)

# 2-D SLAM: log-odds grids, scan matching, the front end, loop closure,
# trajectory metrics and the CARMEN log format. Matching is the hot loop
# of the fusion thread, hence -O3.
usard_add_library(slam
  SOURCES
    src/slam/branch_and_bound_matcher.cpp
    src/slam/carmen_log.cpp
    src/slam/compact_grid.cpp
    src/slam/front_end.cpp
    src/slam/log_odds_grid.cpp
    src/slam/pose_graph.cpp
    src/slam/scan_matcher.cpp
    src/slam/timestamps.cpp
    src/slam/trajectory_metrics.cpp
  PUBLIC_DEPS usard::core
  PRIVATE_DEPS fmt::fmt Ceres::ceres)
target_sources(usard_slam PRIVATE src/state/robot_state_ekf.cpp src/state/input_consistency.cpp src/state/pose_history.cpp)
target_compile_options(usard_slam PRIVATE $<$<CONFIG:Release,RelWithDebInfo>:-O3 -fno-math-errno>)
usard_fuzz_coverage(src/slam/carmen_log.cpp)

# The semantic world model (the Hector paper's section 4): objects from the
# detections' hypotheses, joint association, confidence-weighted Kalman
# updates, label confidence with negative evidence.
usard_add_library(worldmodel
  SOURCES
    src/worldmodel/assignment.cpp
    src/worldmodel/bearing_triangulation.cpp
    src/worldmodel/camera_calibration.cpp
    src/worldmodel/camera_model.cpp
    src/worldmodel/evaluation.cpp
    src/worldmodel/grid_map_query.cpp
    src/worldmodel/hypothesis_builder.cpp
    src/worldmodel/measurement.cpp
    src/worldmodel/world_model.cpp
  PUBLIC_DEPS usard::core usard::slam usard::yaml_schema)
usard_fuzz_coverage(src/worldmodel/camera_calibration.cpp)

# HOG+SVM detection with cv::HOGDescriptor's numerics (the image pyramid
# and cartToPolar come from OpenCV itself). Its inner loops are the hot path
# of the detection stage, hence -O3; no FMA contraction, so that sums round
# as OpenCV's do. -fno-trapping-math (no value changes: it only lets the
# compiler compute both arms of a floating-point select) vectorises the
# angle loop.
usard_add_library(detection
  SOURCES
    src/detection/evaluation.cpp
    src/detection/hog_detector.cpp
    src/detection/hog_grouping.cpp
    src/detection/hog_model.cpp
    src/detection/platt.cpp
    src/detection/resize.cpp
  PUBLIC_DEPS usard::core opencv_core opencv_imgproc
  PRIVATE_DEPS opencv_objdetect fmt::fmt)
target_compile_options(usard_detection PRIVATE
  $<$<COMPILE_LANGUAGE:CXX>:$<$<CONFIG:Release,RelWithDebInfo>:-O3 -fno-math-errno -fno-trapping-math> -ffp-contract=off>)
target_sources(usard_detection PRIVATE src/detection/hog_engine.cpp)

# The CUDA engine where it is built (cmake/UsardCuda.cmake), without FMA
# contraction like the CPU code.
if(USARD_HAVE_CUDA)
  target_sources(usard_detection PRIVATE src/detection/hog_cuda.cu)
  target_compile_options(usard_detection PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-fmad=false>)
  target_link_libraries(usard_detection PRIVATE CUDA::cudart)
else()
  target_sources(usard_detection PRIVATE src/detection/hog_cuda_absent.cpp)
endif()
