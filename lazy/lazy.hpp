#pragma once
/// \file lazy.hpp
/// Lazy loading of shared libraries that only some commands need (HDF5, OpenCV, OpenBLAS,
/// eSpeak NG, libsndfile, libsamplerate): lipbench links a generated stub library instead of the
/// real one (lazy/CMakeLists.txt, lipbench_lazy_library()). Each exported function of the real
/// library gets a trampoline `jmp *table[i]`; the first call of any of them loads the real
/// library with dlopen and patches its table entry, later calls cost one indirect jump.
/// Why: loading these libraries and their ~60 dependencies took 30–40 ms of every command's
/// start (and OpenBLAS starts a busy-waiting thread pool when it is loaded), which `eval` —
/// 0.2 s end to end on a VOCASET-test-sized set — does not need (bench/RESULTS.md).
///
/// A library that cannot be loaded (or lacks a symbol) when it is first needed ends the process
/// with one line on stderr and exit code 2: the trampolines cannot throw. An optional library
/// (OpenSSL's libcrypto for SHA-256, core/sha256.cpp) is declared as a Library of its own and
/// read with try_symbol(), which returns nullptr instead, so that the caller falls back.
#include <cstdint>

namespace lipbench::lazy {

class Library {
 public:
  /// constexpr: constant-initialised, so usable from other libraries' static constructors,
  /// which run before lipbench's own.
  /// `before_load()`, when given, runs once right before the library is loaded (under the load
  /// lock), `on_load(handle)` once right after.
  constexpr explicit Library(const char* soname, void (*on_load)(void*) = nullptr,
                             void (*before_load)() = nullptr) noexcept
      : soname_(soname), on_load_(on_load), before_load_(before_load) {}
  /// Address of `name` in the library, loading it on first use (thread-safe).
  /// Exits the process (code 2, one line naming the library) when it cannot.
  void* symbol(const char* name) noexcept;
  /// For an optional library whose caller has a fallback: the address of `name`, or nullptr when
  /// the library cannot be loaded or lacks it (never exits). A failed load is not retried.
  void* try_symbol(const char* name) noexcept;

 private:
  void* load(bool fatal) noexcept;
  const char* soname_;
  void (*on_load_)(void*);
  void (*before_load_)();
  void* handle_ = nullptr;
  bool failed_ = false;  ///< dlopen failed once (try_symbol); guarded by the load lock
};

/// A data symbol of the real library mirrored by a variable of ours (HDF5's hid_t globals,
/// H5T_NATIVE_FLOAT_g etc., read by the public macros right after a call of H5open()).
struct Mirror {
  const char* name;
  int64_t* ours;
};

}  // namespace lipbench::lazy
