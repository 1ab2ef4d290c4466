find_package(benchmark REQUIRED)

# Simulator cost per stream: tools/bench/run-sim-bench, or build/<preset>/tools/bench/sim_bench.
add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE usard::hal_sim benchmark::benchmark)
target_compile_definitions(sim_bench PRIVATE USARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
usard_target_warnings(sim_bench)
