# One test executable per area so that a broken file in one area does not stop the others.
# Fixtures written by the real producers (numpy, pickle, h5py, PyTorch) are generated at test
# time into ${LIPBENCH_FIXTURES} by tools/make_fixtures.py (a ctest fixture, run first).
set(LIPBENCH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with Debian's numpy (fixtures, references)")
set(LIPBENCH_FIXTURES ${PROJECT_BINARY_DIR}/fixtures)

add_test(NAME make_fixtures
  COMMAND ${LIPBENCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/make_fixtures.py --out ${LIPBENCH_FIXTURES})
set_tests_properties(make_fixtures PROPERTIES FIXTURES_SETUP fixtures)

# Every test executable's compile definitions, the same for all so that they share one precompiled
# header (Catch2, nlohmann/json, Eigen), hosted by lipbench_test_main.
set(LIPBENCH_TEST_DEFINITIONS
  LIPBENCH_FIXTURES="${LIPBENCH_FIXTURES}"
  LIPBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LIPBENCH_PYTHON="${LIPBENCH_PYTHON}"
  LIPBENCH_BIN="${PROJECT_BINARY_DIR}/bin/lipbench")
# The tests' own code is compiled at -O1 in Release (a third less compile time per test file than -O3,
# bench/RESULTS.md "Build and test times"); what they test, the libraries and lipbench, stays -O3.
# -Wno-array-bounds -Wno-stringop-overflow: at -O1 GCC 12 reports false positives inside libstdc++'s std::string copies (as
# -Wrestrict at -O3, see lipbench_warnings).
set(LIPBENCH_TEST_OPTIMIZE $<$<CONFIG:Release>:-O1 -Wno-array-bounds -Wno-stringop-overflow>)
add_library(lipbench_test_main STATIC test_main.cpp test_pch.cpp)
target_compile_options(lipbench_test_main PRIVATE ${LIPBENCH_TEST_OPTIMIZE})
target_link_libraries(lipbench_test_main PUBLIC Catch2::Catch2 nlohmann_json::nlohmann_json Eigen3::Eigen)
target_compile_definitions(lipbench_test_main PRIVATE ${LIPBENCH_TEST_DEFINITIONS})
lipbench_pch(lipbench_test_main <catch2/catch.hpp> <nlohmann/json.hpp> <Eigen/Core>)
set_source_files_properties(test_main.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON  # CATCH_CONFIG_RUNNER comes first
                            SKIP_UNITY_BUILD_INCLUSION ON)

# Every ctest test has a TIMEOUT (seconds; the sanitized tree runs several times slower).
if(LIPBENCH_SANITIZE)
  set(LIPBENCH_TEST_TIMEOUT 900 CACHE STRING "TIMEOUT of every ctest test, in seconds")
else()
  set(LIPBENCH_TEST_TIMEOUT 300 CACHE STRING "TIMEOUT of every ctest test, in seconds")
endif()
set_tests_properties(make_fixtures PROPERTIES TIMEOUT ${LIPBENCH_TEST_TIMEOUT})
# Test cases tagged [render] draw (plot, report --data, ablate): without the renderer
# (-DLIPBENCH_RENDER=OFF, the sanitized tree) they are not registered; those tagged [norender]
# check what such a build says, and are registered only there.
if(LIPBENCH_RENDER)
  set(LIPBENCH_TEST_SPEC "~[norender]")
else()
  set(LIPBENCH_TEST_SPEC "~[render]")
endif()

# The sources that check what a build without the renderer says (only they differ between the two builds).
set_source_files_properties(preprocess/biwi_test.cpp cli/no_renderer_test.cpp PROPERTIES
  COMPILE_DEFINITIONS "LIPBENCH_HAS_RENDERER=$<BOOL:${LIPBENCH_RENDER}>;LIPBENCH_UNITY_ID=")
# (A source with its own definitions is compiled alone, outside the unity batches, where CMake does not
# define LIPBENCH_UNITY_ID: empty, its `namespace LIPBENCH_UNITY_ID` is an anonymous one.)

# lipbench_discover_tests(<target> PROPERTIES ...): as Catch2's catch_discover_tests (a POST_BUILD step
# lists the test cases, a ctest include file registers one test per case), and every test gets the
# labels <target> and its Catch tags (cmake/CatchTestsWithLabels.cmake), so `ctest -L <tag>` works.
function(lipbench_discover_tests target)
  cmake_parse_arguments(D "" "" "EXTRA_ARGS;PROPERTIES" ${ARGN})
  set(include_file "${CMAKE_CURRENT_BINARY_DIR}/${target}_include.cmake")
  set(tests_file "${CMAKE_CURRENT_BINARY_DIR}/${target}_tests.cmake")
  add_custom_command(TARGET ${target} POST_BUILD
    BYPRODUCTS "${tests_file}"
    COMMAND "${CMAKE_COMMAND}" -D "TEST_TARGET=${target}" -D "TEST_EXECUTABLE=$<TARGET_FILE:${target}>"
            -D "TEST_WORKING_DIR=${CMAKE_CURRENT_BINARY_DIR}" -D "TEST_SPEC=${LIPBENCH_TEST_SPEC}"
            -D "TEST_EXTRA_ARGS=${D_EXTRA_ARGS}" -D "TEST_PROPERTIES=${D_PROPERTIES}" -D "CTEST_FILE=${tests_file}"
            -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/CatchTestsWithLabels.cmake"
    VERBATIM)
  file(WRITE "${include_file}"
    "if(EXISTS \"${tests_file}\")\n  include(\"${tests_file}\")\nelse()\n"
    "  add_test(${target}_NOT_BUILT ${target}_NOT_BUILT)\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${include_file}")
endfunction()

# lipbench_test(<name> LIBS <libraries...> SOURCES <files...>): one Catch2 executable whose test
# cases are registered with ctest; every test needs the generated fixtures (FIXTURES_REQUIRED: ctest
# runs make_fixtures first, also for `ctest -R`, and a test whose fixture is missing fails). A test
# that cannot run on this machine says LIPBENCH_SKIP (tests/test_files.hpp) and is reported as
# skipped, not passed.
function(lipbench_test name)
  cmake_parse_arguments(T "" "" "LIBS;SOURCES" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE lipbench_test_main lipbench::core ${T_LIBS})
  target_compile_definitions(${name} PRIVATE ${LIPBENCH_TEST_DEFINITIONS})
  if(NOT LIPBENCH_UNITY)  # each test file is `namespace LIPBENCH_UNITY_ID { ... }`: anonymous file by file
    target_compile_definitions(${name} PRIVATE LIPBENCH_UNITY_ID=)
  endif()
  lipbench_warnings(${name})
  target_compile_options(${name} PRIVATE ${LIPBENCH_TEST_OPTIMIZE})  # after the warnings: -Wno-array-bounds stays
  if(LIPBENCH_PCH)
    target_precompile_headers(${name} REUSE_FROM lipbench_test_main)
  endif()
  # --warn NoTests: a ctest entry whose name matches no test case fails instead of passing empty
  # (a ';' in a TEST_CASE name splits it into two arguments; ',' '[' ']' are escaped).
  # A test case that ran no assertion (CHECK, REQUIRE, ...) fails (test_main.cpp); one that skipped
  # itself (LIPBENCH_SKIP) is reported as skipped by SKIP_REGULAR_EXPRESSION.
  lipbench_discover_tests(${name} EXTRA_ARGS --warn NoTests
    PROPERTIES FIXTURES_REQUIRED fixtures TIMEOUT ${LIPBENCH_TEST_TIMEOUT} SKIP_REGULAR_EXPRESSION LIPBENCH_TEST_SKIPPED)
endfunction()

lipbench_test(test_core SOURCES core/sha256_test.cpp core/strings_test.cpp core/huge_pages_test.cpp core/vertex_array_test.cpp core/atomic_file_test.cpp core/fd_io_test.cpp core/file_hash_test.cpp
  core/option_error_test.cpp)
lipbench_test(test_io_npy LIBS lipbench::io SOURCES io/npy_test.cpp io/npz_test.cpp)
lipbench_test(test_io_pickle LIBS lipbench::io nlohmann_json::nlohmann_json SOURCES io/pickle_test.cpp io/torch_checkpoint_test.cpp)
lipbench_test(test_io_audio_mesh LIBS lipbench::io SOURCES io/audio_test.cpp io/mesh_test.cpp)
lipbench_test(test_io_store LIBS lipbench::io SOURCES io/h5store_test.cpp io/safetensors_test.cpp)
lipbench_test(test_metrics LIBS lipbench::metrics lipbench::io nlohmann_json::nlohmann_json SOURCES
  metrics/alignment_test.cpp
  metrics/dtw_test.cpp
  metrics/lip_distance_test.cpp
  metrics/dialects_test.cpp
  metrics/fdd_precision_test.cpp
  metrics/numpy_crosscheck_test.cpp
  metrics/registry_test.cpp
  metrics/peer_dialects_test.cpp
  metrics/samples_test.cpp
  metrics/slcc_test.cpp
  metrics/scoring_engine_test.cpp
)
lipbench_test(test_preprocess LIBS lipbench::preprocess lipbench::io SOURCES preprocess/synth_test.cpp preprocess/resample_test.cpp preprocess/faceformer_layout_test.cpp preprocess/pack_test.cpp preprocess/references_test.cpp preprocess/biwi_test.cpp preprocess/flame_test.cpp preprocess/flame_kernels_test.cpp
  preprocess/mead_test.cpp)
lipbench_test(test_io_data LIBS lipbench::io SOURCES io/regions_test.cpp io/dataset_test.cpp io/mesh_predictions_test.cpp io/biwi_dataset_test.cpp io/multiface_dataset_test.cpp
  io/mead_layout_test.cpp)
lipbench_test(test_io_fuzz LIBS lipbench::io SOURCES io/fuzz_regressions_test.cpp)
lipbench_test(test_io_errors LIBS lipbench::io SOURCES io/error_kinds_test.cpp)
lipbench_test(test_pipeline LIBS lipbench::pipeline nlohmann_json::nlohmann_json SOURCES
  pipeline/evaluate_test.cpp
  pipeline/run_provenance_test.cpp
  pipeline/prediction_flags_test.cpp
  pipeline/printed_scale_test.cpp
  pipeline/run_inputs_test.cpp
  pipeline/trust_test.cpp
  pipeline/eval_reference_test.cpp
  pipeline/protocol_test.cpp
  pipeline/samples_test.cpp
  pipeline/eval_rates_test.cpp
  pipeline/adapt_test.cpp
  pipeline/provenance_test.cpp
  pipeline/mesh_pred_test.cpp
  pipeline/run_test.cpp
  pipeline/run_load_test.cpp
  pipeline/shard_test.cpp
  pipeline/shard_eval_test.cpp
  pipeline/run_shards_test.cpp
  pipeline/ablate_shards_test.cpp
  pipeline/leaderboard_shards_test.cpp
  pipeline/param_predictions_test.cpp
)
lipbench_test(test_cli LIBS nlohmann_json::nlohmann_json SOURCES
  cli/eval_test.cpp
  cli/inspect_test.cpp
  cli/trust_test.cpp
  cli/output_test.cpp
  cli/mesh_pred_test.cpp
  cli/provenance_test.cpp
  cli/protocol_test.cpp
  cli/printed_scale_test.cpp
  cli/run_inputs_test.cpp
  cli/run_flags_test.cpp
  cli/eval_rates_test.cpp
  cli/fs_error_test.cpp
  cli/no_renderer_test.cpp
  cli/merge_test.cpp
  cli/run_shard_test.cpp
  cli/sweep_shard_test.cpp
  cli/param_predictions_test.cpp
  cli/merge_kinds_test.cpp
  cli/merge_run_test.cpp
  # the metric dialects end to end against their peers' scripts (they run lipbench eval)
  metrics/probtalk3d_eval_test.cpp
  metrics/slcc_eval_test.cpp
)
# 3D MEAD end to end (synth mead-mini, eval with --flame-model, the breakdown against numpy): the
# normal pass only (FLAME's 5023 vertices are slow under ASan; the refusals of the reader and of the
# conversion run sanitized in test_io_data and test_preprocess).
lipbench_test(test_mead LIBS lipbench::preprocess lipbench::io nlohmann_json::nlohmann_json SOURCES cli/mead_eval_test.cpp)
lipbench_test(test_baselines LIBS lipbench::baselines lipbench::io nlohmann_json::nlohmann_json SOURCES baselines/baselines_test.cpp)
# The rendering tests read the drawn PNGs and videos back with OpenCV; without the renderer they are not built.
set(LIPBENCH_RENDER_TESTS "")
set(LIPBENCH_RENDER_TEST_LIBS "")
if(LIPBENCH_RENDER)
  find_package(OpenCV REQUIRED COMPONENTS core imgcodecs videoio)
  set(LIPBENCH_RENDER_TESTS reports/render_test.cpp reports/plot_output_test.cpp)
  set(LIPBENCH_RENDER_TEST_LIBS opencv_core opencv_imgcodecs opencv_videoio)
  # The video tests (reports/video_test.cpp) probe the files with FFmpeg's libavformat, as ffprobe does.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIPBENCH_TEST_LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil)
  list(APPEND LIPBENCH_RENDER_TESTS reports/video_test.cpp)
  list(APPEND LIPBENCH_RENDER_TEST_LIBS PkgConfig::LIPBENCH_TEST_LIBAV)
endif()
lipbench_test(test_reports LIBS lipbench::reports lipbench::render lipbench::io nlohmann_json::nlohmann_json ZLIB::ZLIB ${LIPBENCH_RENDER_TEST_LIBS} SOURCES reports/reports_test.cpp ${LIPBENCH_RENDER_TESTS} reports/ablation_table_test.cpp reports/published_match_test.cpp reports/report_paths_test.cpp
  reports/viewer_test.cpp)
lipbench_test(test_runner LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/kernels_test.cpp runner/imitator_test.cpp runner/tiny_model_test.cpp runner/features_test.cpp runner/faceformer_test.cpp
  runner/families_test.cpp
  runner/tiny_checkpoints_test.cpp)
lipbench_test(test_codetalker LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/codetalker_test.cpp)
lipbench_test(test_adapt LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/adapt_test.cpp)
lipbench_test(test_reliability LIBS nlohmann_json::nlohmann_json SOURCES reliability/determinism_test.cpp reliability/interrupt_test.cpp reliability/fault_test.cpp)

# Rules of the source tree a compiler does not check: every library error names its file, option
# or input; libraries spell no command-line flag; test files keep their unity-build namespace.
add_test(NAME source_rules COMMAND ${LIPBENCH_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/source_rules.py ${PROJECT_SOURCE_DIR})
set_tests_properties(source_rules PROPERTIES LABELS source TIMEOUT ${LIPBENCH_TEST_TIMEOUT})

# The Python module (python/, docs/PYTHON.md): pytest files run with the system Python against
# build/python and the lipbench executable of this tree. Label `python`, so the sanitized pass of
# run.sh (which selects its labels) leaves them out: an ASan-instrumented extension cannot be
# loaded into an uninstrumented interpreter.
if(LIPBENCH_BUILD_PYTHON)
  foreach(f eval score scorer imitator_read model model_ckpt read_h5 landmarks protocol errors shard threads dask params)
    add_test(NAME python_${f}
      COMMAND ${LIPBENCH_PYTHON} -m pytest -q -rs -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${f}.py)
    set_tests_properties(python_${f} PROPERTIES LABELS python TIMEOUT ${LIPBENCH_TEST_TIMEOUT}
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;LIPBENCH_BIN=${PROJECT_BINARY_DIR}/bin/lipbench;PYTHONDONTWRITEBYTECODE=1")
  endforeach()
  # Without Dask's distributed, test_dask.py skips itself with a reason starting with the marker
  # (printed by -rs): ctest reports the test as skipped, not passed.
  set_tests_properties(python_dask PROPERTIES SKIP_REGULAR_EXPRESSION LIPBENCH_TEST_SKIPPED)
endif()

# A real single-node Slurm on localhost (tests/slurm/start_slurm.sh; docs/SCALE.md "Slurm"): the
# test starts munged, slurmctld and slurmd in a temporary folder and submits lipbench job arrays.
# Without Debian's slurm-wlm and munge the script exits 77: ctest reports it skipped, not passed.
# RESOURCE_LOCK: one test cluster at a time (each has its own folder and ports; the lock spares the cores).
foreach(mode cluster eval run_eval ablate)
  add_test(NAME slurm_${mode} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_test.sh ${mode} $<TARGET_FILE:lipbench>)
  # COST: started first, so that their chain (one cluster at a time, ~60 s) runs beside the other
  # tests instead of after them (a fresh build has no ctest cost data).
  set_tests_properties(slurm_${mode} PROPERTIES LABELS slurm TIMEOUT ${LIPBENCH_TEST_TIMEOUT} SKIP_RETURN_CODE 77
    RESOURCE_LOCK lipbench_slurm COST 1000)
endforeach()

# report.html's viewer in headless Chromium (tests/browser/viewer_test.py; docs/REPORTS.md "Viewer"): the
# script makes a tiny set, a report with the viewer, and drives Chromium through the DevTools protocol over
# --remote-debugging-pipe (cdp.py, standard library only). Label browser, so the sanitized pass (which
# selects its labels; it has no renderer for report --data) leaves it out. Without Debian's chromium it
# exits 77: ctest reports it skipped, not passed. COST: started early, beside the other tests (~10-25 s).
if(LIPBENCH_RENDER)
  add_test(NAME browser_viewer
    COMMAND ${LIPBENCH_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/browser/viewer_test.py --lipbench $<TARGET_FILE:lipbench>)
  set_tests_properties(browser_viewer PROPERTIES LABELS browser TIMEOUT ${LIPBENCH_TEST_TIMEOUT} SKIP_RETURN_CODE 77
    COST 500 ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
endif()

# FaceFormer's whole-process prediction from a .pth, for bench/faceformer_bench.sh (not a test).
add_executable(faceformer_predict runner/faceformer_predict.cpp)
target_link_libraries(faceformer_predict PRIVATE lipbench::runner lipbench::io lipbench::core)
lipbench_warnings(faceformer_predict)
add_dependencies(test_runner faceformer_predict)
