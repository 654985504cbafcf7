add_library(lipbench_baselines
  baselines.cpp
  dtw_align.cpp
  features.cpp
  linalg.cpp
  model_file.cpp
)
add_library(lipbench::baselines ALIAS lipbench_baselines)
target_include_directories(lipbench_baselines PUBLIC ${PROJECT_SOURCE_DIR})
# io: audio resampling (features) and safetensors (model files).
target_link_libraries(lipbench_baselines PUBLIC lipbench::core lipbench::metrics lipbench::io PRIVATE lipbench::lazy_opencv_core)
lipbench_warnings(lipbench_baselines)
