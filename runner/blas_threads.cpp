#include "runner/blas_threads.hpp"

#include <cstdlib>

extern "C" void openblas_set_num_threads(int);

namespace lipbench::runner {

// Debian's OpenBLAS 0.3.21 does not recognise AVX-512 AMD processors (Zen 4) and falls back to its
// Haswell (AVX2) kernels; its SkylakeX kernels need exactly AVX-512 F/BW/DQ/VL. OpenBLAS is loaded
// lazily (lazy/lazy.hpp), so the core type can still be chosen before its first call. A user's
// own OPENBLAS_CORETYPE is respected.
void choose_openblas_core() {
  static const bool done = [] {
    if (std::getenv("OPENBLAS_CORETYPE") == nullptr) {
      __builtin_cpu_init();
      if (__builtin_cpu_is("amd") && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
          __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
        ::setenv("OPENBLAS_CORETYPE", "SkylakeX", 0);
    }
    return true;
  }();
  (void)done;
}

void keep_openblas_single_threaded() { openblas_set_num_threads(1); }

}  // namespace lipbench::runner
