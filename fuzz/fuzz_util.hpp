#pragma once
/// \file fuzz_util.hpp
/// Shared pieces of the libFuzzer targets: a scratch folder (on /dev/shm when it exists) for the
/// readers that take paths, and the rule for exceptions — lipbench's own errors (InputError,
/// FormatError, IOError: core/error.hpp) are the expected answer to a bad input; anything else
/// (another exception type, a crash, an ASan/UBSan report) is a finding and must surface.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.hpp"

namespace lipbench::fuzz {

/// A folder private to this process, removed at exit.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    std::filesystem::path base = std::filesystem::is_directory("/dev/shm", ec) ? "/dev/shm" : "/tmp";
    std::string tmpl = (base / "lipbench-fuzz-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) {
      std::perror("mkdtemp");
      std::abort();
    }
    static std::filesystem::path made = tmpl;
    std::atexit([] {
      std::error_code e;
      std::filesystem::remove_all(made, e);
    });
    return made;
  }();
  return dir;
}

/// Writes `n` bytes to `name` in the scratch folder (replacing it) and returns its path.
inline std::string write_file(const std::string& name, const uint8_t* p, size_t n) {
  std::string path = (scratch_dir() / name).string();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (n > 0) f.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(n));
  f.close();
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  return path;
}

/// With LIPBENCH_FUZZ_PRINT_ERRORS set, every expected error's reason is printed to stderr
/// ("lipbench-error: <reason>"), to tally which checks a corpus reaches (bench/fuzz.sh replay).
inline void note_error(const lipbench::Error& e) {
  static const bool print = std::getenv("LIPBENCH_FUZZ_PRINT_ERRORS") != nullptr;
  if (print) std::fprintf(stderr, "lipbench-error: %s\n", e.reason().c_str());
}

/// Runs `body`; lipbench's expected errors end the input quietly, every other exception is
/// reported and aborts (a finding, with the input saved by libFuzzer).
template <class F>
void expect_lipbench_errors(F&& body) {
  try {
    body();
  } catch (const lipbench::InputError& e) {  // FormatError derives from InputError
    note_error(e);
  } catch (const lipbench::IOError& e) {
    note_error(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "unexpected exception (not a lipbench error): %s\n", e.what());
    std::abort();
  }
}

/// Same, and the error must name the input: its file() starts with `file` (docs/ARCHITECTURE.md: every
/// reader error is "path: reason"; npz members are "path[member]", store objects "path:id").
template <class F>
void expect_errors_naming(const std::string& file, F&& body) {
  try {
    body();
  } catch (const lipbench::Error& e) {
    if (dynamic_cast<const lipbench::InputError*>(&e) == nullptr && dynamic_cast<const lipbench::IOError*>(&e) == nullptr) {
      std::fprintf(stderr, "unexpected lipbench error type: %s\n", e.what());
      std::abort();
    }
    if (e.file().rfind(file, 0) != 0) {
      std::fprintf(stderr, "error does not name the file '%s': '%s'\n", file.c_str(), e.what());
      std::abort();
    }
    note_error(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "unexpected exception (not a lipbench error): %s\n", e.what());
    std::abort();
  }
}

}  // namespace lipbench::fuzz
