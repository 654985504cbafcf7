add_library(lipbench_metrics
  placeholder.cpp
)
add_library(lipbench::metrics ALIAS lipbench_metrics)
target_include_directories(lipbench_metrics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_metrics PUBLIC lipbench::core)
lipbench_warnings(lipbench_metrics)
