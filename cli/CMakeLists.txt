add_executable(lipbench
  main.cpp
  baseline.cpp
  compare.cpp
  eval.cpp
  inspect.cpp
  leaderboard.cpp
  pack.cpp
  plot.cpp
  preprocess.cpp
  report.cpp
  synth.cpp
  run.cpp
  adapt.cpp
  ablate.cpp
  merge.cpp
  option_names.cpp
)
target_link_libraries(lipbench PRIVATE lipbench::core lipbench::io lipbench::metrics lipbench::reports lipbench::render lipbench::preprocess lipbench::baselines lipbench::runner lipbench::pipeline CLI11::CLI11)
lipbench_warnings(lipbench)
lipbench_pch(lipbench <CLI/CLI.hpp> <nlohmann/json.hpp> <Eigen/Core>)
