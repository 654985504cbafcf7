# libFuzzer targets, one per parser (bench/fuzz.sh builds and runs them). Configure with clang:
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DLIPBENCH_FUZZ=ON -DLIPBENCH_TESTS=OFF
# The top-level LIPBENCH_FUZZ option instruments every library for coverage, ASan and UBSan.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "LIPBENCH_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14")
endif()

function(lipbench_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE lipbench::io)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  lipbench_warnings(${name})
endfunction()

lipbench_fuzzer(fuzz_npy)
lipbench_fuzzer(fuzz_npz)
lipbench_fuzzer(fuzz_pickle)
lipbench_fuzzer(fuzz_safetensors)
lipbench_fuzzer(fuzz_torch)
lipbench_fuzzer(fuzz_regions)
lipbench_fuzzer(fuzz_predictions)
lipbench_fuzzer(fuzz_h5attrs)
# fuzz_h5attrs builds HDF5 files itself (HDF5's C API, through the lazily loaded library).
target_link_libraries(fuzz_h5attrs PRIVATE lipbench::lazy_hdf5)
target_compile_definitions(fuzz_h5attrs PRIVATE ${HDF5_DEFINITIONS})
