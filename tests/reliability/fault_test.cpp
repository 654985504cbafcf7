// Write faults for every command that writes a result (eval, pack, run in both modes, adapt):
//  - a full disk: a 64 KiB tmpfs, smaller than every output (the disk fills up mid-write), and
//    for eval also a tmpfs already filled to the last byte;
//  - a file-size limit (RLIMIT_FSIZE through prlimit; runs as any user, and is the fallback when
//    the tmpfs cannot be mounted): lipbench must ignore SIGXFSZ and report EFBIG;
//  - a read-only output folder: a tmpfs remounted read-only (root; chmod does not stop root),
//    chmod 0555 otherwise.
// Expected: exit 2, exactly one line "lipbench: <destination>: <reason>" naming the file and the
// OS reason, and the output folder exactly as before (no partial or temporary file).
#include <catch2/catch.hpp>

#include <algorithm>

#include "reliability/reliability_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::test::rel;
using Catch::Contains;

namespace {

/// A tmpfs mounted on a fresh folder for the scope (root only); `mounted` says whether it worked.
struct TmpfsMount {
  test::ScratchDir dir{"tmpfs"};
  bool mounted = false;
  explicit TmpfsMount(const std::string& options) {
    auto r = test::run("mount -t tmpfs -o " + options + " lipbench-test " + dir.path.string());
    mounted = r.exit_code == 0;
    if (!mounted) WARN("cannot mount a tmpfs (" << r.err << "); using the fallback");
  }
  bool remount_read_only() { return test::run("mount -o remount,ro " + dir.path.string()).exit_code == 0; }
  ~TmpfsMount() {
    if (mounted) test::run("umount " + dir.path.string());
  }
  std::string operator/(const std::string& name) const { return dir / name; }
};

/// Fills the file system of `dir` to the last byte with one file; returns its size.
size_t fill_up(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f != nullptr);
  std::setvbuf(f, nullptr, _IONBF, 0);
  const std::vector<char> block(4096, 'x');
  size_t total = 0;
  while (std::fwrite(block.data(), 1, block.size(), f) == block.size()) total += block.size();
  // The last partial block, byte by byte.
  while (std::fwrite("x", 1, 1, f) == 1) ++total;
  std::fclose(f);
  return total;
}

/// Exit 2, one line naming `named` (prefix) with `reason`.
void expect_write_error(const test::RunResult& r, const std::string& named, const std::string& reason) {
  INFO("stderr: " << r.err << "stdout: " << r.out);
  CHECK(r.exit_code == 2);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.rfind("lipbench: " + named, 0) == 0);
  CHECK_THAT(r.err, Contains(reason));
  CHECK_THAT(r.err, !Contains("internal error"));
}

/// The commands under test, writing into `out` (a folder); `named` is the file the error must name.
struct WriteCase {
  std::string name, args, named;
};

struct Inputs {
  std::string mini, tiny, wav, eval_data, eval_pred;
};

/// Inputs shared by the fault tests; the eval workload has enough sequences for a JSON > 64 KiB.
Inputs& inputs() {
  static test::ScratchDir work("faults-in");
  static Inputs in = [] {
    Inputs i;
    i.mini = synth_dataset("mini");
    i.tiny = synth_dataset("tiny");
    i.wav = work / "speech.wav";
    write_wav(i.wav, 4.0);
    const EvalWorkload w = make_eval_workload(work.path / "eval", 400, 20, 60);
    i.eval_data = w.data;
    i.eval_pred = w.pred;
    return i;
  }();
  return in;
}

std::vector<WriteCase> write_cases(const std::string& out) {
  const Inputs& in = inputs();
  const std::string m = " --model " + kTinyModel;
  return {
      {"eval", "eval --data " + in.eval_data + " --pred " + in.eval_pred + " --metrics lip_max,l2_face --quiet --json " +
                   out + "/r.json --csv " + out + "/r.csv",
       out + "/r.json"},
      {"pack", "pack --data " + in.tiny + " --quiet --force --out " + out + "/s.h5", out + "/s.h5"},
      {"run --audio", "run" + m + " --audio " + in.wav + " --template " + in.mini + "/template.ply --quiet --out " + out +
                          "/p.npy",
       out + "/p.npy"},
      {"run --data", "run" + m + " --data " + in.mini + " --split test --quiet --force --out " + out + "/pred",
       out + "/pred"},
      {"adapt", "adapt" + m + " --data " + in.mini + " --subject " + kTestSubject +
                    " --refs 2 --epochs 2,2 --quiet --out " + out + "/a.safetensors",
       out + "/a.safetensors"},
  };
}

/// Puts a previous result at every destination (they must survive a failed write).
void previous_results(const std::string& out) {
  std::ofstream(out + "/r.json") << "{\"previous\": true}\n";
  std::ofstream(out + "/s.h5") << "previous store";
  std::ofstream(out + "/p.npy") << "previous prediction";
  fs::create_directories(out + "/pred");
  std::ofstream(out + "/pred/previous.npy") << "previous prediction";
  std::ofstream(out + "/a.safetensors") << "previous model";
}

}  // namespace

TEST_CASE("reliability: full disk: every command exits 2 naming the file, nothing is left", "[reliability][faults]") {
  inputs();
  TmpfsMount disk("size=64k");
  // Not allowed to mount (not root, or a container without CAP_SYS_ADMIN): reported to ctest as
  // skipped, not passed. The RLIMIT_FSIZE test below covers the same write paths either way.
  if (!disk.mounted) LIPBENCH_SKIP("cannot mount a tmpfs; the file-size-limit test covers the write paths");
  for (const WriteCase& c : write_cases(disk.dir.path.string())) {
    SECTION(c.name) {
      auto r = test::lipbench(c.args);
      expect_write_error(r, c.named, "No space left on device");
      CHECK(snapshot(disk.dir.path).empty());  // no partial file, no temporary file or folder
    }
  }
}

TEST_CASE("reliability: full disk: eval on a disk already full to the last byte", "[reliability][faults]") {
  inputs();
  TmpfsMount disk("size=64k");
  if (!disk.mounted) LIPBENCH_SKIP("cannot mount a tmpfs; the file-size-limit test covers the write paths");
  const size_t filled = fill_up(disk / "filler");
  CHECK(filled >= 60 * 1024);
  const WriteCase c = write_cases(disk.dir.path.string()).front();
  auto r = test::lipbench(c.args);
  expect_write_error(r, c.named, "No space left on device");
  const auto left = snapshot(disk.dir.path);
  CHECK(left.size() == 1);
  CHECK(left.count("filler") == 1);
}

TEST_CASE("reliability: file-size limit: SIGXFSZ is ignored, EFBIG is reported, nothing is left", "[reliability][faults]") {
  REQUIRE(test::run("prlimit --version").exit_code == 0);
  for (const WriteCase& c : write_cases("OUT")) {
    SECTION(c.name) {
      test::ScratchDir out("fsize");
      std::string args = c.args, named = c.named;
      for (std::string* s : {&args, &named})
        for (size_t p; (p = s->find("OUT")) != std::string::npos;) s->replace(p, 3, out.path.string());
      // 64 KiB per file: below every output, above stdout/stderr.
      auto r = test::run("prlimit --fsize=65536 " + std::string(LIPBENCH_BIN) + " " + args);
      expect_write_error(r, named, "File too large");
      CHECK(snapshot(out.path).empty());
    }
  }
}

TEST_CASE("reliability: read-only output folder: exit 2 naming the file, previous results untouched", "[reliability][faults]") {
  inputs();
  TmpfsMount disk("size=16m");
  std::string reason;
  std::unique_ptr<test::ScratchDir> plain;
  std::string out;
  if (disk.mounted) {
    out = disk.dir.path.string();
    previous_results(out);
    REQUIRE(disk.remount_read_only());
    reason = "Read-only file system";
  } else {
    // Without mount: chmod, which stops everyone but root.
    REQUIRE(::geteuid() != 0);  // root without mount has no read-only folder to test with
    plain = std::make_unique<test::ScratchDir>("readonly");
    out = plain->path.string();
    previous_results(out);
    fs::permissions(out, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                             fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
    fs::permissions(out + "/pred", fs::perms::owner_read | fs::perms::owner_exec);
    reason = "Permission denied";
  }
  const auto before = snapshot(out);
  REQUIRE(before.size() == 6);
  for (const WriteCase& c : write_cases(out)) {
    SECTION(c.name) {
      auto r = test::lipbench(c.args);
      expect_write_error(r, c.named, reason);
      CHECK(snapshot(out) == before);
    }
  }
  if (plain) {
    fs::permissions(out, fs::perms::owner_all);
    fs::permissions(out + "/pred", fs::perms::owner_all);
  }
}

TEST_CASE("reliability: eval writes its result files all or none", "[reliability][faults]") {
  // --json into a writable folder, --csv into a read-only one: the JSON must not appear alone
  // (eval commits its outputs together after all were written).
  inputs();
  TmpfsMount disk("size=1m");
  test::ScratchDir ok("eval-set");
  std::unique_ptr<test::ScratchDir> plain;
  std::string ro, reason;
  if (disk.mounted) {
    ro = disk.dir.path.string();
    REQUIRE(disk.remount_read_only());
    reason = "Read-only file system";
  } else {
    REQUIRE(::geteuid() != 0);
    plain = std::make_unique<test::ScratchDir>("readonly-csv");
    ro = plain->path.string();
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    reason = "Permission denied";
  }
  std::ofstream(ok / "r.json") << "{\"previous\": true}\n";
  const Inputs& in = inputs();
  auto r = test::lipbench("eval --data " + in.eval_data + " --pred " + in.eval_pred + " --metrics lip_max --quiet --json " +
                          ok / "r.json" + " --csv " + ro + "/r.csv --markdown " + ok / "r.md");
  expect_write_error(r, ro + "/r.csv", reason);
  const auto left = snapshot(ok.path);
  CHECK(left.size() == 1);
  CHECK(test::slurp(ok / "r.json") == "{\"previous\": true}\n");
  if (plain) fs::permissions(ro, fs::perms::owner_all);
}

}  // namespace LIPBENCH_UNITY_ID
