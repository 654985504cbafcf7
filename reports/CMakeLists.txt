add_library(lipbench_reports
  evaluation.cpp
  tables.cpp
)
add_library(lipbench::reports ALIAS lipbench_reports)
target_include_directories(lipbench_reports PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_reports PUBLIC lipbench::core lipbench::metrics nlohmann_json::nlohmann_json Threads::Threads)
lipbench_warnings(lipbench_reports)
