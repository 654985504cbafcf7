#pragma once
// Expensive test inputs built once per test run instead of once per test process (ctest runs every
// test case in its own process): a folder under the fixtures folder, filled once for a key (say the
// SHA-256 of the lipbench binary and of the model it runs) and reused by every later process, and
// by later runs, until the key changes.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>

#include "core/sha256.hpp"
#include "test_util.hpp"

namespace lipbench::test {

/// `<fixtures>/cache/<name>`, filled by `build(folder)` unless it was filled before with the same
/// `key`. Processes running in parallel take a lock: one builds while the others wait, then they all
/// read the same folder (treat it as read-only). A build that fails (a REQUIRE inside `build`
/// throws) or is interrupted writes no stamp, so the next process starts it again from scratch.
inline std::string cached_folder(const std::string& name, const std::string& key,
                                 const std::function<void(const std::string&)>& build) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(LIPBENCH_FIXTURES) / "cache" / name;
  fs::create_directories(dir.parent_path());
  const int lock = ::open((dir.string() + ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  REQUIRE(lock >= 0);
  REQUIRE(::flock(lock, LOCK_EX) == 0);
  struct Unlock {
    int fd;
    ~Unlock() { ::close(fd); }  // closing releases the lock, also when `build` throws
  } unlock{lock};
  const std::string stamp_file = dir.string() + ".stamp";
  std::ifstream in(stamp_file, std::ios::binary);
  const std::string stamp((std::istreambuf_iterator<char>(in)), {});
  if (fs::is_directory(dir) && stamp == key + "\n") return dir.string();
  std::error_code ec;
  fs::remove(stamp_file, ec);
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  build(dir.string());
  std::ofstream(stamp_file, std::ios::binary) << key << "\n";
  return dir.string();
}

/// A synthetic dataset (`lipbench synth --preset P`), generated once per build into the fixtures
/// folder and reused by later test processes (ctest runs every test case in its own process), through
/// the shared cache of tests/test_cache.hpp (one process generates while the others wait). The key is
/// the lipbench binary's size and mtime, so a rebuilt binary regenerates it.
inline std::string synth_dataset(const std::string& preset) {
  struct stat st {};
  REQUIRE(::stat(LIPBENCH_BIN, &st) == 0);
  const std::string key = std::to_string(st.st_size) + " " + std::to_string(st.st_mtim.tv_sec) + "." +
                          std::to_string(st.st_mtim.tv_nsec);
  return cached_folder("synth_" + preset, key, [&preset](const std::string& out) {
           auto r = test::lipbench("synth --preset " + preset + " --out " + out + "/data -q");
           INFO(r.err);
           REQUIRE(r.exit_code == 0);
         }) +
         "/data";
}

/// The committed tiny model on the synthetic mini set, built once per run for every test executable
/// that needs it (tests/runner/tiny_model_test.cpp, tests/cli/provenance_test.cpp), keyed by the
/// SHA-256 of the lipbench binary and of the model. The folder holds mini/ (`synth --preset mini`),
/// pred_imitator/ (`run --data mini --split test`), static.safetensors and pred_static/ (the static
/// baseline fitted on train), imitator.json and static.json (`eval --split test --json`).
inline std::string tiny_model_run() {
  const std::string key = sha256_file(LIPBENCH_BIN) + " " + sha256_file(kTinyModel);
  return cached_folder("tiny_model", key, [](const std::string& out) {
    const std::string mini = out + "/mini";
    auto r = lipbench("synth --preset mini --out " + mini + " -q");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    r = lipbench("run --model " + kTinyModel + " --data " + mini + " --split test --threads 2 --quiet --out " + out +
                 "/pred_imitator");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    r = lipbench("baseline fit static --data " + mini + " --out " + out + "/static.safetensors --quiet");
    REQUIRE(r.exit_code == 0);
    r = lipbench("baseline predict " + out + "/static.safetensors --data " + mini + " --split test --quiet --out " + out +
                 "/pred_static");
    REQUIRE(r.exit_code == 0);
    for (const std::string name : {"imitator", "static"}) {
      r = lipbench("eval --data " + mini + " --pred " + out + "/pred_" + name + " --split test --quiet --json " + out + "/" +
                   name + ".json");
      INFO(r.err);
      REQUIRE(r.exit_code == 0);
    }
  });
}

}  // namespace lipbench::test
