add_library(lipbench_baselines
  static_mean.cpp
)
add_library(lipbench::baselines ALIAS lipbench_baselines)
target_include_directories(lipbench_baselines PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_baselines PUBLIC lipbench::core lipbench::metrics PRIVATE opencv_core)
lipbench_warnings(lipbench_baselines)
