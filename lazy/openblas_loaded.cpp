// Runs once when OpenBLAS is loaded (lazy.hpp): the runner keeps OpenBLAS single-threaded from
// its first use on — its own threading gives results that depend on the thread count, and the
// runner's products are split into fixed chunks instead (runner/kernels.cpp).
#include <dlfcn.h>

extern "C" void lipbench_lazy_openblas_loaded(void* handle) {
  auto set_threads = reinterpret_cast<void (*)(int)>(::dlsym(handle, "openblas_set_num_threads"));
  if (set_threads != nullptr) set_threads(1);
}
