find_package(OpenMP REQUIRED COMPONENTS CXX)
add_library(lipbench_runner
  adapt.cpp
  config.cpp
  families.cpp
  model.cpp
  imitator.cpp
  wav2vec2.cpp
  faceformer.cpp
  blas_threads.cpp
  block_pool.cpp
  codetalker.cpp
  kernels.cpp
  motion_decoder.cpp
  weight_binder.cpp
)
add_library(lipbench::runner ALIAS lipbench_runner)
target_include_directories(lipbench_runner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_runner
  PUBLIC lipbench::core lipbench::io
  PRIVATE lipbench::lazy_openblas OpenMP::OpenMP_CXX Threads::Threads nlohmann_json::nlohmann_json)
lipbench_warnings(lipbench_runner)
# Compiled file by file (no unity batches, CMakeLists.txt): wav2vec2.cpp, faceformer.cpp and
# motion_decoder.cpp each keep small private helpers of the same names.
set_target_properties(lipbench_runner PROPERTIES UNITY_BUILD OFF)
# The element-wise kernels (GELU's exp and erf, the NaN scan) hold compares that GCC vectorises
# only without -ftrapping-math; lipbench never enables floating-point traps, so the results are
# the same, computed 8 lanes at a time.
set_source_files_properties(kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
