# The multi-step jobs between the libraries and the commands (docs/ARCHITECTURE.md): every
# `cli/` file parses flags, calls one function here and prints what it returns.
add_library(lipbench_pipeline
  evaluate.cpp
  eval_result.cpp
  merge.cpp
  lip_source.cpp
  protocols.cpp
  sample_metrics.cpp
  slcc_eval.cpp
  plot_data.cpp
  leaderboard.cpp
  adapt.cpp
  ablate.cpp
  report.cpp
  report_viewer.cpp
  result_paths.cpp
  prediction_checks.cpp
  param_predictions.cpp
  printed_scale.cpp
  inspect.cpp
  inspect_file.cpp
  run_provenance.cpp
  run_inputs.cpp
  run.cpp
  shard.cpp
  shard_records.cpp
  merge_runs.cpp
  merge_ablation.cpp
  merge_leaderboard.cpp
)
add_library(lipbench::pipeline ALIAS lipbench_pipeline)
target_include_directories(lipbench_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_pipeline PUBLIC lipbench::core lipbench::io lipbench::preprocess lipbench::metrics
                      lipbench::baselines lipbench::runner lipbench::reports lipbench::render nlohmann_json::nlohmann_json)
lipbench_warnings(lipbench_pipeline)
