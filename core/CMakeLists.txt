add_library(lipbench_core
  atomic_file.cpp
  fd_io.cpp
  huge_pages.cpp
  file_hash.cpp
  progress.cpp
  region.cpp
  rng.cpp
  sha256.cpp
  signals.cpp
  strings.cpp
  vertex_array.cpp
)
add_library(lipbench::core ALIAS lipbench_core)
configure_file(version.hpp.in ${PROJECT_BINARY_DIR}/generated/core/version.hpp @ONLY)
target_include_directories(lipbench_core PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(lipbench_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE lipbench_lazy_common)
lipbench_warnings(lipbench_core)
