# One test executable per area so that a broken file in one area does not stop the others.
# Fixtures written by the real producers (numpy, pickle, h5py, PyTorch) are generated at test
# time into ${LIPBENCH_FIXTURES} by tools/make_fixtures.py (a ctest fixture, run first).
set(LIPBENCH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with Debian's numpy (fixtures, references)")
set(LIPBENCH_FIXTURES ${PROJECT_BINARY_DIR}/fixtures)

add_test(NAME make_fixtures
  COMMAND ${LIPBENCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/make_fixtures.py --out ${LIPBENCH_FIXTURES})
set_tests_properties(make_fixtures PROPERTIES FIXTURES_SETUP fixtures)

add_library(lipbench_test_main STATIC test_main.cpp)
target_link_libraries(lipbench_test_main PUBLIC Catch2::Catch2)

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
  target_compile_definitions(${name} PRIVATE
    LIPBENCH_FIXTURES="${LIPBENCH_FIXTURES}"
    LIPBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LIPBENCH_PYTHON="${LIPBENCH_PYTHON}"
    LIPBENCH_BIN="${PROJECT_BINARY_DIR}/bin/lipbench")
  lipbench_warnings(${name})
  # --warn NoTests: a ctest entry whose name matches no test case fails instead of passing empty
  # (a ';' in a TEST_CASE name splits it into two arguments; ',' '[' ']' are escaped by Catch.cmake).
  catch_discover_tests(${name} EXTRA_ARGS --warn NoTests PROPERTIES FIXTURES_REQUIRED fixtures LABELS ${name}
    SKIP_REGULAR_EXPRESSION LIPBENCH_TEST_SKIPPED)
endfunction()

lipbench_test(test_core SOURCES core/sha256_test.cpp core/vertex_array_test.cpp core/atomic_file_test.cpp core/fd_io_test.cpp core/file_hash_test.cpp)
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
  metrics/scoring_engine_test.cpp
)
lipbench_test(test_preprocess LIBS lipbench::preprocess lipbench::io SOURCES preprocess/synth_test.cpp preprocess/resample_test.cpp preprocess/faceformer_layout_test.cpp preprocess/pack_test.cpp preprocess/references_test.cpp preprocess/biwi_test.cpp)
lipbench_test(test_io_data LIBS lipbench::io SOURCES io/regions_test.cpp io/dataset_test.cpp io/mesh_predictions_test.cpp io/biwi_dataset_test.cpp io/multiface_dataset_test.cpp)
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
)
lipbench_test(test_baselines LIBS lipbench::baselines lipbench::io nlohmann_json::nlohmann_json SOURCES baselines/baselines_test.cpp)
lipbench_test(test_reports LIBS lipbench::reports lipbench::render lipbench::io nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_videoio SOURCES reports/reports_test.cpp reports/render_test.cpp reports/ablation_table_test.cpp reports/published_match_test.cpp reports/plot_output_test.cpp reports/report_paths_test.cpp)
lipbench_test(test_runner LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/kernels_test.cpp runner/imitator_test.cpp runner/tiny_model_test.cpp runner/features_test.cpp runner/faceformer_test.cpp
  runner/families_test.cpp)
lipbench_test(test_codetalker LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/codetalker_test.cpp)
lipbench_test(test_adapt LIBS lipbench::runner lipbench::io nlohmann_json::nlohmann_json SOURCES runner/adapt_test.cpp)
lipbench_test(test_reliability LIBS nlohmann_json::nlohmann_json SOURCES reliability/determinism_test.cpp reliability/interrupt_test.cpp reliability/fault_test.cpp)

# The Python module (python/, docs/PYTHON.md): pytest files run with the system Python against
# build/python and the lipbench executable of this tree. Label `python`, so the sanitized pass of
# run.sh (which selects its labels) leaves them out: an ASan-instrumented extension cannot be
# loaded into an uninstrumented interpreter.
if(LIPBENCH_BUILD_PYTHON)
  foreach(f eval score scorer imitator_read model read_h5 landmarks protocol errors)
    add_test(NAME python_${f}
      COMMAND ${LIPBENCH_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${f}.py)
    set_tests_properties(python_${f} PROPERTIES LABELS python
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;LIPBENCH_BIN=${PROJECT_BINARY_DIR}/bin/lipbench;PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()

# FaceFormer's whole-process prediction from a .pth, for bench/faceformer_bench.sh (not a test).
add_executable(faceformer_predict runner/faceformer_predict.cpp)
target_link_libraries(faceformer_predict PRIVATE lipbench::runner lipbench::io lipbench::core)
lipbench_warnings(faceformer_predict)
add_dependencies(test_runner faceformer_predict)
