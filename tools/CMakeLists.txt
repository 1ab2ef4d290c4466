add_subdirectory(usarctl)
