add_library(lipbench_metrics
  alignment.cpp
  dtw.cpp
  dtw_face.cpp
  fdd.cpp
  frame_kernels.cpp
  input_checks.cpp
  lip_distance.cpp
  lip_sync.cpp
  lve.cpp
  mtm.cpp
  per_vertex_error.cpp
  registry.cpp
  samples.cpp
  slcc.cpp
  scoring_engine.cpp
  sequence_scorer.cpp
  velocity.cpp
  vertex_error.cpp
)
add_library(lipbench::metrics ALIAS lipbench_metrics)
target_include_directories(lipbench_metrics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_metrics PUBLIC lipbench::core Threads::Threads)
lipbench_warnings(lipbench_metrics)
# The kernels take square roots of squared norms (never negative): without errno handling the
# compiler can use vector square roots. Results are unchanged (sqrt is correctly rounded either way).
# No contraction into FMA anywhere in the kernels (their results must not depend on the CPU).
set_source_files_properties(frame_kernels.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-ffp-contract=off")
