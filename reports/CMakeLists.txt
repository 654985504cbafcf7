add_library(lipbench_reports
  result_json.cpp
  tables.cpp
  compare.cpp
  stats.cpp
  escape.cpp
  ablation_table.cpp
  report.cpp
  render_md.cpp
  render_html.cpp
  render_tex.cpp
  viewer.cpp
  viewer_page.cpp
)
add_library(lipbench::reports ALIAS lipbench_reports)
target_include_directories(lipbench_reports PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_reports PUBLIC lipbench::core lipbench::metrics nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE ZLIB::ZLIB)  # the viewer's data is deflated (viewer.cpp)
# bundled published tables (report --published seed-table1)
target_compile_definitions(lipbench_reports PRIVATE LIPBENCH_PUBLISHED_DIR="${CMAKE_CURRENT_SOURCE_DIR}/published")
lipbench_warnings(lipbench_reports)

# Rendering is split in two so that lipbench itself never loads VTK (~100 shared libraries,
# OpenGL, MPI, ...: 0.07 s of start-up for every command, bench/RESULTS.md):
# - lipbench_render (static, linked into lipbench): the public API of plot.hpp / heatmap.hpp /
#   headless.hpp — validation, atomic files, Xvfb; libX11 is dlopen'ed by headless.cpp;
# - lipbench_render_plugin = lib/liblipbench_render.so: the VTK drawing, dlopen'ed by
#   render_loader.cpp the first time something is drawn (render_plugin.hpp).
# With -DLIPBENCH_RENDER=OFF neither VTK, MPI nor FFmpeg's libraries are looked for and the plugin is not
# built: render_loader.cpp then says that this build has no renderer (exit 2).
find_package(X11 REQUIRED)
if(LIPBENCH_RENDER)
  # The video is encoded with Debian's FFmpeg libraries (reports/video_encode.cpp, docs/REPORTS.md).
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIPBENCH_LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
  # VTK 9.1 on Debian needs MPI's C component found first.
  find_package(MPI REQUIRED COMPONENTS C)
  find_package(VTK REQUIRED COMPONENTS CommonCore RenderingCore RenderingOpenGL2 ChartsCore
               ViewsContext2D RenderingContextOpenGL2 IOImage InteractionStyle RenderingFreeType
               RenderingAnnotation IOExport IOExportPDF FiltersCore)
  add_library(lipbench_render_plugin MODULE
    render_plugin.cpp
    plot_vtk.cpp
    heatmap_vtk.cpp
    video_vtk.cpp
    video_encode.cpp
  )
  set_target_properties(lipbench_render_plugin PROPERTIES
    OUTPUT_NAME lipbench_render
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_include_directories(lipbench_render_plugin PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(lipbench_render_plugin PRIVATE ${VTK_LIBRARIES} PkgConfig::LIPBENCH_LIBAV)
  target_link_options(lipbench_render_plugin PRIVATE -Wl,--no-undefined)
  vtk_module_autoinit(TARGETS lipbench_render_plugin MODULES ${VTK_LIBRARIES})
  lipbench_warnings(lipbench_render_plugin)
endif()

add_library(lipbench_render
  headless.cpp
  plot.cpp
  heatmap.cpp
  video.cpp
  render_loader.cpp
)
add_library(lipbench::render ALIAS lipbench_render)
target_include_directories(lipbench_render PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(lipbench_render SYSTEM PRIVATE ${X11_INCLUDE_DIR})
target_link_libraries(lipbench_render PUBLIC lipbench::core PRIVATE ${CMAKE_DL_LIBS})
if(LIPBENCH_RENDER)
  target_compile_definitions(lipbench_render PRIVATE
    LIPBENCH_RENDER_PLUGIN_BUILD_PATH="$<TARGET_FILE:lipbench_render_plugin>")
  add_dependencies(lipbench_render lipbench_render_plugin)  # whatever links the renderer gets the plugin built
else()
  target_compile_definitions(lipbench_render PRIVATE LIPBENCH_NO_RENDERER)
endif()
lipbench_warnings(lipbench_render)
