#include "lazy/lazy.hpp"

#include <dlfcn.h>
#include <link.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <mutex>

namespace lipbench::lazy {
namespace {

[[noreturn]] void fail(const char* soname, const char* what, const char* detail) noexcept {
  std::fprintf(stderr, "%s: %s (%s); this command needs it: install the package that provides it\n", soname, what,
               detail ? detail : "unknown error");
  std::fflush(stderr);
  ::_exit(2);
}

std::mutex& load_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

void* Library::load(bool fatal) noexcept {
  void* h = __atomic_load_n(&handle_, __ATOMIC_ACQUIRE);
  if (h != nullptr) return h;
  std::lock_guard<std::mutex> lock(load_mutex());
  h = handle_;
  if (h == nullptr) {
    if (failed_ && !fatal) return nullptr;
    if (before_load_ != nullptr) before_load_();
    h = ::dlopen(soname_, RTLD_NOW | RTLD_LOCAL);
    if (h == nullptr) {
      if (!fatal) {
        failed_ = true;
        return nullptr;
      }
      fail(soname_, "cannot load the shared library", ::dlerror());
    }
    if (on_load_ != nullptr) on_load_(h);
    __atomic_store_n(&handle_, h, __ATOMIC_RELEASE);
  }
  return h;
}

namespace {

/// Whether `f`, found by dlsym in `h`, is defined by that library itself, not back in lipbench
/// (a trampoline) or in another library.
bool defined_in(void* f, void* h) noexcept {
  Dl_info info{};
  link_map* lm = nullptr;
  return ::dladdr(f, &info) != 0 && ::dlinfo(h, RTLD_DI_LINKMAP, &lm) == 0 && lm != nullptr &&
         reinterpret_cast<uintptr_t>(info.dli_fbase) == static_cast<uintptr_t>(lm->l_addr);
}

}  // namespace

void* Library::try_symbol(const char* name) noexcept {
  void* h = load(false);
  if (h == nullptr) return nullptr;
  void* f = ::dlsym(h, name);
  return f != nullptr && defined_in(f, h) ? f : nullptr;
}

void* Library::symbol(const char* name) noexcept {
  void* h = load(true);
  void* f = ::dlsym(h, name);
  if (f == nullptr) fail(soname_, name, "symbol not found in the installed library");
  // The definition must come from the library itself, never back from lipbench (the trampoline).
  if (!defined_in(f, h)) fail(soname_, name, "resolves outside the library");
  return f;
}

}  // namespace lipbench::lazy
