// H5open() for the lazily loaded HDF5 (lazy.hpp): HDF5's public macros read global ids right
// after calling H5open() — `#define H5T_NATIVE_FLOAT (H5OPEN H5T_NATIVE_FLOAT_g)` with
// `#define H5OPEN H5open(),` — so lipbench's copies of those globals (generated in
// lazy_hdf5.cpp) are filled from the real library here, once it is initialised.
#include <cstdint>
#include <mutex>

extern "C" {
void* lipbench_lazy_hdf5_symbol(const char* name);
void lipbench_lazy_hdf5_copy_mirrors();
int H5open(void);  // herr_t H5open(void) in H5public.h

int H5open(void) {
  static int (*real)(void) = reinterpret_cast<int (*)(void)>(lipbench_lazy_hdf5_symbol("H5open"));
  const int r = real();
  static std::once_flag once;
  if (r >= 0) std::call_once(once, [] { lipbench_lazy_hdf5_copy_mirrors(); });  // ids live until H5close
  return r;
}
}
