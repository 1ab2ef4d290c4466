add_subdirectory(usarctl)
add_subdirectory(usar-sim)
add_subdirectory(bench)
