#pragma once
/// \file blas_threads.hpp
/// How the runner sets up OpenBLAS: its core type (chosen before the library's first call) and a
/// single OpenBLAS thread, because OpenBLAS's own threading gives products whose rounding depends
/// on the thread count; the runner splits products into fixed column chunks instead
/// (kernels.cpp), so that results are bit-identical for any --threads.
///
///   choose_openblas_core();            // before the first BLAS call (OpenBLAS is loaded lazily)
///   keep_openblas_single_threaded();   // then split the work in the runner's own threads
/// set_kernel_threads (kernels.hpp) calls both.

namespace lipbench::runner {

/// Sets OPENBLAS_CORETYPE=SkylakeX on AMD processors with AVX-512 F/BW/DQ/VL (once per process)
/// unless the user set OPENBLAS_CORETYPE: Debian's OpenBLAS 0.3.21 does not recognise them and
/// falls back to its AVX2 kernels. Effective only before OpenBLAS is loaded (lazy/lazy.hpp).
void choose_openblas_core();

/// openblas_set_num_threads(1); also done when OpenBLAS is loaded (lazy/openblas_loaded.cpp).
void keep_openblas_single_threaded();

}  // namespace lipbench::runner
