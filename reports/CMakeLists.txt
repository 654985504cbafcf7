add_library(lipbench_reports
  evaluation.cpp
  tables.cpp
  compare.cpp
  report.cpp
)
add_library(lipbench::reports ALIAS lipbench_reports)
target_include_directories(lipbench_reports PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_reports PUBLIC lipbench::core lipbench::metrics nlohmann_json::nlohmann_json Threads::Threads)
# bundled published tables (report --published seed-table1)
target_compile_definitions(lipbench_reports PRIVATE LIPBENCH_PUBLISHED_DIR="${CMAKE_CURRENT_SOURCE_DIR}/published")
lipbench_warnings(lipbench_reports)

# Everything that renders with VTK (and needs an X display, headless.hpp) lives in its own target,
# so that the table and comparison code links without VTK.
find_package(X11 REQUIRED)
add_library(lipbench_render
  headless.cpp
  plot.cpp
  heatmap.cpp
)
add_library(lipbench::render ALIAS lipbench_render)
target_include_directories(lipbench_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_render PUBLIC lipbench::core PRIVATE ${VTK_LIBRARIES} X11::X11)
vtk_module_autoinit(TARGETS lipbench_render MODULES ${VTK_LIBRARIES})
lipbench_warnings(lipbench_render)
