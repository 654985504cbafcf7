#pragma once
// Reading files back in tests: whole text files and JSON, and the check that a fixture exists.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "test_util.hpp"

namespace lipbench::test {

/// The whole file as bytes ("" when it cannot be opened).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// The whole text file; the test fails when the file cannot be opened.
inline std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  REQUIRE(in.good());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The cells of a Markdown table row `| a | b |`, trimmed of spaces.
inline std::vector<std::string> table_cells(const std::string& row) {
  std::vector<std::string> out;
  std::string cur;
  for (size_t i = 1; i < row.size(); ++i) {
    if (row[i] == '|') {
      const auto b = cur.find_first_not_of(' '), e = cur.find_last_not_of(' ');
      out.push_back(b == std::string::npos ? "" : cur.substr(b, e - b + 1));
      cur.clear();
    } else {
      cur += row[i];
    }
  }
  return out;
}

/// `got` is within `rel` of `want`, relative to the larger magnitude, plus an absolute `floor`.
inline bool close_rel(double got, double want, double rel = 1e-9, double floor = 1e-15) {
  return std::abs(got - want) <= rel * std::max(std::abs(got), std::abs(want)) + floor;
}

/// Lines (newline characters) in `s`.
inline size_t count_lines(const std::string& s) { return static_cast<size_t>(std::count(s.begin(), s.end(), '\n')); }

/// The file starts with PNG's signature.
inline bool is_png(const std::string& path) { return slurp(path).rfind(std::string("\x89PNG\r\n\x1a\n", 8), 0) == 0; }

/// Restores DISPLAY (set or unset) at scope exit.
struct EnvGuard {
  std::string old;
  bool had = false;
  EnvGuard() {
    if (const char* d = std::getenv("DISPLAY")) had = true, old = d;
  }
  ~EnvGuard() {
    if (had) ::setenv("DISPLAY", old.c_str(), 1);
    else ::unsetenv("DISPLAY");
  }
  EnvGuard(const EnvGuard&) = delete;
  EnvGuard& operator=(const EnvGuard&) = delete;
};

/// Fails the test unless the generated fixture `path` exists. A missing fixture means the ctest
/// setup test `make_fixtures` (tools/make_fixtures.py) did not run or failed; a test that skipped
/// itself then would pass without checking anything.
inline void require_fixture(const std::string& path) {
  INFO("fixture " << path << " is missing: it is written by tools/make_fixtures.py (ctest's make_fixtures setup test)");
  REQUIRE(std::filesystem::exists(path));
}

/// Ends the current test case as skipped, for a precondition of the machine only (no permission
/// to mount a tmpfs, say), never for a missing fixture. ctest then reports the test as "Skipped",
/// not "Passed": tests/CMakeLists.txt sets SKIP_REGULAR_EXPRESSION to this marker.
#define LIPBENCH_SKIP(reason)                      \
  do {                                             \
    WARN("LIPBENCH_TEST_SKIPPED: " << reason);     \
    return;                                        \
  } while (0)

/// Parses a JSON file; the test fails when the file cannot be opened.
inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  return nlohmann::json::parse(in);
}

/// A folder job left `<p>.tmp-*` beside `p` (its temporary output was not cleaned up).
inline bool has_temp_sibling(const std::filesystem::path& p) {
  const std::string stem = p.filename().string() + ".tmp-";
  for (const auto& e : std::filesystem::directory_iterator(p.parent_path()))
    if (e.path().filename().string().rfind(stem, 0) == 0) return true;
  return false;
}

/// Runs `script` with the tests' Python (Debian's numpy: the independent checker) from `dir`'s
/// check.py with `args`; the test fails when it exits non-zero (its output is shown).
inline void run_python_check(const ScratchDir& dir, const std::string& script, const std::string& args) {
  { std::ofstream(dir / "check.py") << script; }
  auto r = run(std::string(LIPBENCH_PYTHON) + " " + (dir / "check.py") + " " + args);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
}

/// A scratch folder written by the fixture script tools/fixtures/<script> (`--out <folder>`) on its
/// first use in the test process; the test fails when the script exits non-zero (its stderr shown).
class FixtureDir {
 public:
  FixtureDir(std::string tag, std::string script) : tag_(std::move(tag)), script_(std::move(script)) {}
  const ScratchDir& operator()() const {
    if (!dir_) {
      auto d = std::make_unique<ScratchDir>(tag_);
      auto r = run(std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/fixtures/" + script_ + " --out " +
                   d->path.string());
      INFO(r.err);
      REQUIRE(r.exit_code == 0);
      dir_ = std::move(d);
    }
    return *dir_;
  }

 private:
  std::string tag_, script_;
  mutable std::unique_ptr<ScratchDir> dir_;
};

/// Runs `lipbench eval <args>` with its --json written into `dir`; returns that JSON (the test
/// fails when eval exits non-zero).
inline nlohmann::json eval_json(const ScratchDir& dir, const std::string& args) {
  const std::string out = dir / ("result-" + std::to_string(std::rand()) + ".json");
  auto r = lipbench("eval " + args + " --json " + out + " --quiet");
  INFO("eval " << args << "\n" << r.err);
  REQUIRE(r.exit_code == 0);
  return read_json(out);
}

/// SHA-256 of a file by Python's hashlib (not lipbench's own implementation).
inline std::string hashlib_sha256(const std::string& path) {
  auto r = run(std::string(LIPBENCH_PYTHON) + " -c \"import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],'rb')"
                                              ".read()).hexdigest())\" " + path);
  REQUIRE(r.exit_code == 0);
  std::string h = r.out;
  while (!h.empty() && (h.back() == '\n' || h.back() == '\r')) h.pop_back();
  REQUIRE(h.size() == 64);
  return h;
}

}  // namespace lipbench::test
