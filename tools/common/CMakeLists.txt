# Helpers shared by the command-line tools.
usard_add_library(tools_common SOURCES src/progress_bar.cpp)
