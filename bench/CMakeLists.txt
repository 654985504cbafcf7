# Google Benchmark programs for the kernels (bench/run_benchmarks.sh builds and runs them; figures
# in bench/RESULTS.md). Built only with -DLIPBENCH_BENCH=ON. The shell scripts next to them compare
# whole lipbench commands with their peers and need no build option.
find_package(benchmark REQUIRED)

# lipbench_bench(<name> LIBS <libraries...> SOURCES <files...>)
function(lipbench_bench name)
  cmake_parse_arguments(B "" "" "LIBS;SOURCES" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE benchmark::benchmark ${B_LIBS})
  lipbench_warnings(${name})
endfunction()

# lazy_openblas: the plain cblas_sgemm beside the runner's products, through the same lazily
# loaded OpenBLAS (cblas.h and the trampolines) that the runner calls.
lipbench_bench(lipbench_bench_runner LIBS lipbench::runner lipbench::lazy_openblas SOURCES bench_runner_kernels.cpp)
lipbench_bench(lipbench_bench_metrics LIBS lipbench::metrics SOURCES bench_metrics.cpp)
