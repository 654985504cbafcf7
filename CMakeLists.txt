cmake_minimum_required(VERSION 3.25)
# C is enabled because VTK's MPI dependency (find_package(MPI COMPONENTS C)) needs it.
project(lipbench VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(LIPBENCH_WERROR "Treat warnings as errors (CI)" OFF)
option(LIPBENCH_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(LIPBENCH_TESTS "Build the tests" ON)
option(LIPBENCH_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; see bench/fuzz.sh)" OFF)
option(LIPBENCH_BENCH "Build the Google Benchmark programs in bench/ (see bench/run_benchmarks.sh)" OFF)
option(LIPBENCH_PYTHON_MODULE "Build the Python module build/python/lipbench (docs/PYTHON.md)" ON)

if(LIPBENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(LIPBENCH_FUZZ)  # everything the fuzzers link is instrumented for coverage, ASan and UBSan
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=fuzzer-no-link,address,undefined>
                      $<$<COMPILE_LANGUAGE:C,CXX>:-fno-sanitize-recover=undefined> -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Per-target warnings (docs/ARCHITECTURE.md, "Build"): call lipbench_warnings(target) on every target we own.
function(lipbench_warnings target)
  # -Wno-restrict: GCC 12 reports false positives inside libstdc++'s string concatenation
  # (GCC bug 105329) at -O3.
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion -Wno-restrict)
  if(LIPBENCH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# ---- dependencies (Debian bookworm packages; run.sh installs them) ----
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
pkg_check_modules(ESPEAK REQUIRED IMPORTED_TARGET espeak-ng)
pkg_check_modules(OPENBLAS REQUIRED IMPORTED_TARGET openblas)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
# VTK 9.1 on Debian needs MPI's C component found first.
find_package(MPI REQUIRED COMPONENTS C)
find_package(VTK REQUIRED COMPONENTS CommonCore RenderingCore RenderingOpenGL2 ChartsCore
             ViewsContext2D RenderingContextOpenGL2 IOImage InteractionStyle RenderingFreeType
             RenderingAnnotation IOExport IOExportPDF FiltersCore)

add_subdirectory(lazy)  # lazily loaded shared libraries (lazy/lazy.hpp)
add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(preprocess)
add_subdirectory(metrics)
add_subdirectory(baselines)
add_subdirectory(runner)
add_subdirectory(reports)
add_subdirectory(pipeline)  # multi-step jobs under the commands
add_subdirectory(cli)
# Not in sanitized or fuzzing trees: an ASan-instrumented extension cannot be loaded into the
# uninstrumented system interpreter (and run.sh's sanitized pass does not select it).
set(LIPBENCH_BUILD_PYTHON OFF)
if(LIPBENCH_PYTHON_MODULE AND NOT LIPBENCH_SANITIZE AND NOT LIPBENCH_FUZZ)
  set(LIPBENCH_BUILD_PYTHON ON)
  add_subdirectory(python)  # `import lipbench` (docs/PYTHON.md); after every library it binds
endif()

if(LIPBENCH_TESTS)
  enable_testing()
  find_package(Catch2 REQUIRED)
  include(Catch)
  add_subdirectory(tests)
endif()
if(LIPBENCH_FUZZ)
  add_subdirectory(fuzz)
endif()
if(LIPBENCH_BENCH)
  add_subdirectory(bench)
endif()
