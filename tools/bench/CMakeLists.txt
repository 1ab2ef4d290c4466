find_package(benchmark REQUIRED)

# Simulator cost per stream: tools/bench/run-sim-bench, or build/<preset>/tools/bench/sim_bench.
add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE usard::hal_sim benchmark::benchmark)
target_compile_definitions(sim_bench PRIVATE USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
usard_target_warnings(sim_bench)

# SLAM costs (front end per scan against hector's schedule, loop-closure
# search, pose-graph optimisation, EKF steps, map memory).
add_executable(slam_bench slam_bench.cpp)
target_link_libraries(slam_bench PRIVATE usard::slam usard::offline_slam benchmark::benchmark)
target_include_directories(slam_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit)
target_compile_definitions(slam_bench PRIVATE USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
usard_target_warnings(slam_bench)

# HOG detection: our engine against cv::HOGDescriptor::detectMultiScale on the
# same PETS frames at 640x480, the same detectors and parameters, 1 and 2
# threads, in one run.
add_executable(hog_bench hog_bench.cpp)
target_link_libraries(hog_bench PRIVATE usard::detection usard::daemon opencv_objdetect opencv_videoio
                      benchmark::benchmark)
target_compile_definitions(hog_bench PRIVATE USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The floor measurement compiles like the engine (usard::detection): -O3, no contraction.
target_compile_options(hog_bench PRIVATE $<$<CONFIG:Release,RelWithDebInfo>:-O3> -ffp-contract=off)
usard_target_warnings(hog_bench)

# The world model: one frame's step with 50 objects and 20 hypotheses, the
# joint association against a greedy reference, the visibility ray cast.
add_executable(world_model_bench world_model_bench.cpp)
target_link_libraries(world_model_bench PRIVATE usard::worldmodel benchmark::benchmark)
usard_target_warnings(world_model_bench)

# Crash safety: the fusion thread's hand-off to the journal against writing
# the record itself (measured in the same run), an fsync per record, and the
# map state's encoding and atomic write.
add_executable(journal_bench journal_bench.cpp)
target_link_libraries(journal_bench PRIVATE usard::daemon benchmark::benchmark)
usard_target_warnings(journal_bench)

# Loop closure beside a 40 Hz, 1081-beam front end in real time: the worker's
# backlog and the front end's time with and without it, in one run.
add_executable(loop_closure_backlog loop_closure_backlog.cpp)
target_link_libraries(loop_closure_backlog PRIVATE usard::daemon usard::hal_sim CLI11::CLI11 fmt::fmt)
usard_target_warnings(loop_closure_backlog)
