# Warnings are errors in the project's own code. Third-party headers (Eigen,
# OpenCV, Catch2) are included as SYSTEM so their warnings do not count.
add_library(sb_warnings INTERFACE)
target_compile_options(sb_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Werror
  -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-align
  -Wnull-dereference -Wimplicit-fallthrough -Wmissing-declarations)
add_library(sb::warnings ALIAS sb_warnings)
