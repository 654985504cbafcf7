add_executable(lipbench
  main.cpp
  inspect.cpp
)
target_link_libraries(lipbench PRIVATE lipbench::core lipbench::io lipbench::metrics CLI11::CLI11)
lipbench_warnings(lipbench)
