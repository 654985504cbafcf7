// Runs once when OpenBLAS is loaded (lazy.hpp): the runner keeps OpenBLAS single-threaded from
// its first use on — its own threading gives results that depend on the thread count, and the
// runner's products are split into fixed chunks instead (runner/kernels.cpp).
#include <dlfcn.h>

#include <cstdlib>

// OpenBLAS starts its thread pool when it is loaded, from OPENBLAS_NUM_THREADS (else one thread per
// core), and a new pool spins on sched_yield for a while: on 2 cores that took up to a tenth of the
// CPU time of a 4 s `lipbench run` away from the runner's own threads. lipbench never runs
// OpenBLAS multi-threaded, so the pool is made empty. (The variable stays set for the rest of the
// process; the programs lipbench starts, Xvfb and ffmpeg, do not use OpenBLAS.)
extern "C" void lipbench_lazy_openblas_before_load() { ::setenv("OPENBLAS_NUM_THREADS", "1", 1); }

extern "C" void lipbench_lazy_openblas_loaded(void* handle) {
  auto set_threads = reinterpret_cast<void (*)(int)>(::dlsym(handle, "openblas_set_num_threads"));
  if (set_threads != nullptr) set_threads(1);
}
