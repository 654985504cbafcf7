#pragma once
// Helpers of the reliability tests: running lipbench as a child process whose stderr is a
// pseudo-terminal (so its progress bars are drawn and the test can wait for them before it sends a
// signal), snapshots of output folders, cached synthetic datasets, small file writers.
#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"

namespace lipbench::test::rel {

namespace fs = std::filesystem;

using test::kTinyModel;
using test::synth_dataset;  // tests/test_cache.hpp
/// The test subject of the synthetic presets (splits.json: test and adapt).
inline const std::string kTestSubject = "SynthTalk_000006_TA";

/// Every regular file under `dir` (relative path → bytes) and every folder (relative path → "<dir>").
inline std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> m;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const std::string rel = fs::relative(it->path(), dir).string();
    if (it->is_directory()) {
      m[rel] = "<dir>";
    } else {
      m[rel] = slurp(it->path().string());
    }
  }
  return m;
}

/// Names in a snapshot, for readable failure messages.
inline std::string names(const std::map<std::string, std::string>& m) {
  std::string s;
  for (const auto& [k, v] : m) s += (s.empty() ? "" : ", ") + k;
  return "[" + s + "]";
}

/// A running lipbench: stderr on a pseudo-terminal (progress bars drawn), stdout to a file.
struct Child {
  pid_t pid = -1;
  int master = -1;
  std::string err;  ///< stderr read so far
  std::string out_path;
  int exit_code = -1;

  Child() = default;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      int st = 0;
      ::waitpid(pid, &st, 0);
    }
    if (master >= 0) ::close(master);
    if (!out_path.empty()) std::remove(out_path.c_str());
  }

  /// Reads what is available on stderr within `ms` milliseconds; false once the child closed it.
  bool pump(int ms) {
    if (master < 0) return false;
    pollfd p{master, POLLIN, 0};
    int r = ::poll(&p, 1, ms);
    if (r <= 0) return true;
    char buf[4096];
    ssize_t n = ::read(master, buf, sizeof buf);
    if (n <= 0) {  // EIO: the child side of the terminal is closed (the child exited)
      ::close(master);
      master = -1;
      return false;
    }
    err.append(buf, static_cast<size_t>(n));
    return true;
  }

  /// Waits until `ready(stderr so far)` holds; false when the child exits first or on timeout.
  bool wait_for(const std::function<bool(const std::string&)>& ready, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      if (ready(err)) return true;
      if (!pump(50)) return ready(err);
    }
    return false;
  }

  /// User + system CPU seconds the child has used so far (/proc/PID/stat), -1 when it is gone.
  double cpu_seconds() const {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string s((std::istreambuf_iterator<char>(in)), {});
    size_t p = s.rfind(')');
    if (p == std::string::npos) return -1;
    std::vector<std::string> f;
    std::string cur;
    for (size_t i = p + 2; i < s.size(); ++i) {
      if (s[i] == ' ') {
        f.push_back(cur);
        cur.clear();
      } else {
        cur += s[i];
      }
    }
    if (f.size() < 13) return -1;
    if (f[0] == "Z") return -1;  // zombie: exited
    const double tick = static_cast<double>(::sysconf(_SC_CLK_TCK));
    return (std::stod(f[11]) + std::stod(f[12])) / tick;
  }

  /// Waits until the child has done `secs` of CPU work (it is past start-up, inside the long
  /// computation); false when it exits first or on timeout.
  bool wait_for_cpu(double secs, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      const double c = cpu_seconds();
      if (c < 0) return false;
      if (c >= secs) return true;
      pump(20);
    }
    return false;
  }

  /// Waits for the exit (SIGKILL after `timeout_s`), drains stderr; exit status, or 128 + signal.
  int finish(double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    int st = 0;
    for (;;) {
      pid_t r = ::waitpid(pid, &st, WNOHANG);
      if (r == pid) break;
      if (std::chrono::steady_clock::now() > end) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &st, 0);
        err += "\n[test: killed after " + std::to_string(timeout_s) + " s]";
        break;
      }
      pump(20);
    }
    pid = -1;
    while (pump(0)) {
    }
    exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return exit_code;
  }

  std::string out() const { return slurp(out_path); }
};

/// Starts `lipbench args...` with stderr on a fresh pseudo-terminal.
inline std::unique_ptr<Child> spawn(const std::vector<std::string>& args) {
  auto c = std::make_unique<Child>();
  c->master = ::posix_openpt(O_RDWR | O_NOCTTY);
  REQUIRE(c->master >= 0);
  REQUIRE(::grantpt(c->master) == 0);
  REQUIRE(::unlockpt(c->master) == 0);
  const std::string slave = ::ptsname(c->master);
  char tmpl[] = "/tmp/lipbench-rel-stdout-XXXXXX";
  int ofd = ::mkstemp(tmpl);
  REQUIRE(ofd >= 0);
  c->out_path = tmpl;
  std::vector<std::string> argv_s = {LIPBENCH_BIN};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::setsid();  // own session: the terminal's signals (a Ctrl-C at ctest) are not the test's
    int s = ::open(slave.c_str(), O_RDWR | O_NOCTTY);
    int in = ::open("/dev/null", O_RDONLY);
    if (s < 0 || in < 0) ::_exit(126);
    ::dup2(in, 0);
    ::dup2(ofd, 1);
    ::dup2(s, 2);
    ::unsetenv("LIPBENCH_NO_PROGRESS");
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(ofd);
  c->pid = pid;
  return c;
}

/// A progress bar `label [###...] k/N` with k ≥ `min_count` has been drawn.
inline std::function<bool(const std::string&)> progress_at_least(const std::string& label, int min_count) {
  return [label, min_count](const std::string& err) {
    const std::regex re(label + " \\[[#.]*\\] ([0-9]+)/([0-9]+)");
    for (auto it = std::sregex_iterator(err.begin(), err.end(), re); it != std::sregex_iterator(); ++it)
      if (std::stoi((*it)[1].str()) >= min_count) return true;
    return false;
  };
}

/// Little-endian float32 C-order npy file (written here, independent of lipbench's writer).
inline void write_npy_f32(const std::string& path, const std::vector<int64_t>& shape, const std::vector<float>& data) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += std::to_string(shape[i]) + (shape.size() == 1 || i + 1 < shape.size() ? ", " : "");
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
  while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
  dict += '\n';
  std::ofstream f(path, std::ios::binary);
  f.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(dict.size() & 0xff), static_cast<char>(dict.size() >> 8)};
  f.write(len, 2);
  f << dict;
  f.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(float)));
  REQUIRE(f.good());
}

/// 16-bit PCM mono WAV at 16 kHz: a syllable-like modulated tone plus seeded noise.
inline void write_wav(const std::string& path, double seconds, uint32_t seed = 1) {
  const uint32_t rate = 16000, n = static_cast<uint32_t>(seconds * rate);
  std::vector<int16_t> s(n);
  uint32_t x = seed;
  for (uint32_t i = 0; i < n; ++i) {
    x = x * 1664525u + 1013904223u;
    const double t = static_cast<double>(i) / rate;
    const double noise = (static_cast<double>(x >> 8) / 16777216.0 - 0.5) * 0.1;
    const double v = 0.4 * std::sin(2 * M_PI * 180 * t) * (0.5 + 0.5 * std::sin(2 * M_PI * 4 * t)) + noise;
    s[i] = static_cast<int16_t>(std::lround(v * 32767 * 0.8));
  }
  auto u32 = [](std::ofstream& f, uint32_t v) {
    const char b[4] = {static_cast<char>(v), static_cast<char>(v >> 8), static_cast<char>(v >> 16), static_cast<char>(v >> 24)};
    f.write(b, 4);
  };
  auto u16 = [](std::ofstream& f, uint16_t v) {
    const char b[2] = {static_cast<char>(v), static_cast<char>(v >> 8)};
    f.write(b, 2);
  };
  std::ofstream f(path, std::ios::binary);
  f.write("RIFF", 4);
  u32(f, 36 + n * 2);
  f.write("WAVEfmt ", 8);
  u32(f, 16);
  u16(f, 1);
  u16(f, 1);
  u32(f, rate);
  u32(f, rate * 2);
  u16(f, 2);
  u16(f, 16);
  f.write("data", 4);
  u32(f, n * 2);
  f.write(reinterpret_cast<const char*>(s.data()), static_cast<std::streamsize>(s.size() * 2));
  REQUIRE(f.good());
}

/// A FaceFormer-layout ground truth (60 fps) and a prediction folder (30 fps) of `copies`
/// sequences of one subject: one GT file and one prediction file, linked under every id, so the
/// eval work grows with `copies` but the disk use does not. V vertices, T60 frames.
struct EvalWorkload {
  std::string data, pred;
};
inline EvalWorkload make_eval_workload(const fs::path& root, int copies, int64_t V, int64_t T60) {
  EvalWorkload w{(root / "gt").string(), (root / "pred").string()};
  fs::create_directories(root / "gt" / "vertices_npy");
  fs::create_directories(root / "pred");
  std::vector<float> gt(static_cast<size_t>(T60 * V * 3)), pr(static_cast<size_t>(T60 / 2 * V * 3));
  for (int64_t t = 0; t < T60; ++t)
    for (int64_t j = 0; j < V * 3; ++j)
      gt[static_cast<size_t>(t * V * 3 + j)] = static_cast<float>(0.01 * std::sin(0.05 * static_cast<double>(t) + 0.3 * static_cast<double>(j)));
  for (int64_t t = 0; t < T60 / 2; ++t)
    for (int64_t j = 0; j < V * 3; ++j)
      pr[static_cast<size_t>(t * V * 3 + j)] = gt[static_cast<size_t>(2 * t * V * 3 + j)] + 0.001f * static_cast<float>((j * 7 + t) % 5);
  write_npy_f32((root / "gt.npy").string(), {T60, V * 3}, gt);
  write_npy_f32((root / "pred.npy").string(), {T60 / 2, V * 3}, pr);
  std::ofstream(root / "gt" / "regions.json")
      << R"({"regions": {"lips": [1, 2, 3, 4, 5, 6, 7, 8], "forehead": [10, 11], "eye_region": [12, 13]}, "lip_pair": {"upper": 2, "lower": 6}})";
  for (int k = 0; k < copies; ++k) {
    const std::string id = "Subject_A_sentence" + std::to_string(1000 + k) + ".npy";
    fs::create_symlink(root / "gt.npy", root / "gt" / "vertices_npy" / id);
    fs::create_symlink(root / "pred.npy", root / "pred" / id);
  }
  return w;
}

}  // namespace lipbench::test::rel
