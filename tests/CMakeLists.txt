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

function(lipbench_test name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE lipbench_test_main lipbench::core lipbench::io lipbench::metrics)
  target_compile_definitions(${name} PRIVATE
    LIPBENCH_FIXTURES="${LIPBENCH_FIXTURES}"
    LIPBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LIPBENCH_PYTHON="${LIPBENCH_PYTHON}"
    LIPBENCH_BIN="$<TARGET_FILE:lipbench>")
  lipbench_warnings(${name})
  catch_discover_tests(${name} PROPERTIES FIXTURES_REQUIRED fixtures)
endfunction()

lipbench_test(test_core core/sha256_test.cpp core/vertex_array_test.cpp core/atomic_file_test.cpp)
lipbench_test(test_io_npy io/npy_test.cpp io/npz_test.cpp)
lipbench_test(test_io_pickle io/pickle_test.cpp)
lipbench_test(test_io_audio_mesh io/audio_test.cpp io/mesh_test.cpp)
lipbench_test(test_io_store io/h5store_test.cpp io/safetensors_test.cpp)
lipbench_test(test_metrics
  metrics/alignment_test.cpp
  metrics/dtw_test.cpp
  metrics/lip_distance_test.cpp
  metrics/dialects_test.cpp
  metrics/numpy_crosscheck_test.cpp
)
