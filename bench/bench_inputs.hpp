#pragma once
/// \file bench_inputs.hpp
/// What the Google Benchmark programs of bench/ share: deterministic inputs (fixed seeds, so that
/// every run measures the same data), the counters every benchmark reports, and a main() that
/// records the settings that change the figures (OPENBLAS_CORETYPE) in the JSON context.
///
///   std::vector<float> x = bench::normal_values(size_t(T) * 768, /*seed=*/1);
///   bench::timed_loop(state, y.data(), [&] { kernel(x.data(), y.data()); });
///   bench::report_flops(state, 2.0 * M * N * K);      // "GFLOP/s"
///   bench::report_bytes(state, bytes_read_per_call);  // bytes_per_second
///   int main(int argc, char** argv) { return bench::run(argc, argv); }
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace lipbench::bench {

/// n values from N(0, scale²), from a fixed seed: float for vertices and weights, double for
/// curves (e.g. a lip distance curve, mm).
template <class T = float>
std::vector<T> normal_values(size_t n, uint32_t seed, T scale = T(1)) {
  std::mt19937 g(seed);
  std::normal_distribution<T> d(T(0), scale);
  std::vector<T> v(n);
  for (T& x : v) x = d(g);
  return v;
}

/// The benchmark loop: `call()` once per iteration, its output `out` kept alive and memory
/// clobbered, so that the compiler neither drops the call nor hoists it out of the loop.
template <class F>
void timed_loop(benchmark::State& state, const void* out, F&& call) {
  for (auto _ : state) {
    call();
    benchmark::DoNotOptimize(out);
    benchmark::ClobberMemory();
  }
}

/// Registration settings of every benchmark here: microseconds, and 0.2 s of warm-up first (loads
/// OpenBLAS, faults in the buffers, fills the caches). `->Apply(bench::cpu_time)` for
/// single-threaded kernels: the process's CPU time is what other processes on a shared machine
/// disturb least. `->Apply(bench::wall_time)` for the runner's kernels: their threads are OpenMP
/// workers, whose CPU time the main thread's clock does not see.
inline void cpu_time(benchmark::internal::Benchmark* b) { b->Unit(benchmark::kMicrosecond)->MinWarmUpTime(0.2); }
inline void wall_time(benchmark::internal::Benchmark* b) { cpu_time(b->UseRealTime()); }

/// Counter "GFLOP/s": `flops` floating-point operations per iteration (a multiply-add is 2).
/// The value is in GFLOP, so that the JSON holds GFLOP/s directly.
inline void report_flops(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

/// bytes_per_second: `bytes` read per iteration (the input the kernel has to stream).
inline void report_bytes(benchmark::State& state, double bytes) {
  state.SetBytesProcessed(static_cast<int64_t>(bytes * static_cast<double>(state.iterations())));
}

/// main() of every bench program: OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE as the process got them
/// (the environment of the development machine sets Haswell; unset, lipbench picks SkylakeX on
/// AVX-512 AMD CPUs itself), then the benchmarks selected on the command line.
inline int run(int argc, char** argv) {
  for (const char* name : {"OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"}) {
    const char* v = std::getenv(name);
    benchmark::AddCustomContext(name, v != nullptr ? v : "unset");
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

}  // namespace lipbench::bench
