cmake_minimum_required(VERSION 3.25)
# C is enabled because HDF5's C component, the assembler of lazy/ and (with LIPBENCH_RENDER) VTK's MPI
# dependency (find_package(MPI COMPONENTS C)) need it.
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
# The rendering plugin lib/liblipbench_render.so (reports/CMakeLists.txt): VTK, MPI and FFmpeg's libraries are
# looked for only when it is ON. OFF: everything else builds; plot, report --data and ablate exit 2 saying this
# build has no renderer, and the tests that draw are not registered (tests/CMakeLists.txt).
option(LIPBENCH_RENDER "Build the VTK rendering plugin (plot, report figures, ablate figures)" ON)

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

# Precompiled headers (bench/RESULTS.md, "Build and test times"): lipbench_pch(target <headers...>)
# precompiles them with the common standard headers for one target. Used where the profile shows
# a gain: the CLI (CLI11, nlohmann/json) and the tests (Catch2, one header shared by every test
# executable). In the libraries, code generation, not parsing, is most of each file's time.
option(LIPBENCH_PCH "Precompile the heavy third-party headers" ON)
if(LIPBENCH_PCH AND CMAKE_CXX_COMPILER_LAUNCHER MATCHES "ccache")
  # ccache caches compilations that use a precompiled header only with these sloppiness flags.
  set(CMAKE_CXX_COMPILER_LAUNCHER env CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
      ${CMAKE_CXX_COMPILER_LAUNCHER})
endif()
set(LIPBENCH_PCH_STD <algorithm> <cmath> <cstdint> <filesystem> <fstream> <functional> <map> <memory> <sstream>
    <string> <vector>)
function(lipbench_pch target)
  if(LIPBENCH_PCH)
    target_precompile_headers(${target} PRIVATE ${LIPBENCH_PCH_STD} ${ARGN})
  endif()
endfunction()

# Unity builds (bench/RESULTS.md, "Build and test times"): each target's sources are compiled in
# batches, LIPBENCH_UNITY_BATCH files to one translation unit, so the heavy headers (nlohmann/json,
# Eigen, CLI11, <filesystem>) are parsed and their templates instantiated and optimised once per
# batch instead of once per file. It changes no result: nothing is compiled with -ffast-math or
# -mfma, so neither inlining across files nor the order of the files can change a floating-point
# operation. Names private to a file must not clash with another file's (anonymous namespaces
# share the batch): the tests wrap each file in `namespace LIPBENCH_UNITY_ID` (unique per file,
# anonymous without unity). OFF compiles file by file (quicker to rebuild after a one-file edit).
option(LIPBENCH_UNITY "Compile each target's sources in batches (CMake unity build)" ON)
set(LIPBENCH_UNITY_BATCH 8 CACHE STRING "Source files per unity translation unit")
if(LIPBENCH_UNITY)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE ${LIPBENCH_UNITY_BATCH})
  set(CMAKE_UNITY_BUILD_UNIQUE_ID LIPBENCH_UNITY_ID)
endif()

# ---- dependencies (Debian bookworm packages; run.sh installs them) ----
# Only what (nearly) every library needs is found here; a dependency of one folder is found in that
# folder: OpenCV's core in lazy/ (baselines' FFT), VTK, MPI and FFmpeg's libraries in reports/ (the
# rendering plugin, LIPBENCH_RENDER), OpenMP in runner/, Catch2 and OpenCV's image codecs in tests/.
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
  add_subdirectory(tests)
endif()
if(LIPBENCH_FUZZ)
  add_subdirectory(fuzz)
endif()
if(LIPBENCH_BENCH)
  add_subdirectory(bench)
endif()
