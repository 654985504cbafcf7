add_executable(lipbench
  main.cpp
  eval.cpp
  inspect.cpp
  synth.cpp
)
target_link_libraries(lipbench PRIVATE lipbench::core lipbench::io lipbench::metrics lipbench::reports lipbench::preprocess CLI11::CLI11)
lipbench_warnings(lipbench)
