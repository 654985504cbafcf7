// SIGINT / SIGTERM while eval, pack, run (single file and --data) and adapt are mid-work: the
// process exits 130 (docs/CLI.md) with a message on stderr, leaves no temporary file or folder,
// and a result that existed before is byte-identical afterwards.
//
// "Mid-work" is established by an event, not a sleep: lipbench runs with stderr on a
// pseudo-terminal, so it draws its progress bars, and the signal is sent once a bar shows that
// part of the loop is done (for the single-file run, which has no bar, once the process has
// spent CPU time in the forward pass). Exit code 130 rather than 0 then proves the signal
// arrived before the result was committed, and the "interrupted" message that lipbench's own
// handler (not the default action, which prints nothing) handled it.
#include <catch2/catch.hpp>

#include "reliability/reliability_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::test::rel;
using Catch::Contains;

namespace {

const char* signal_name(int sig) { return sig == SIGINT ? "SIGINT" : "SIGTERM"; }

/// Sends `sig` once `ready` holds, then checks exit code, message and the folder's contents.
void interrupt_and_check(const std::vector<std::string>& args, int sig, const fs::path& out_dir,
                         const std::function<bool(Child&)>& ready) {
  const auto before = snapshot(out_dir);
  auto c = spawn(args);
  const bool mid_work = ready(*c);
  INFO(signal_name(sig) << "; stderr: " << c->err);
  REQUIRE(mid_work);  // the command was still working when the signal was sent
  REQUIRE(::kill(c->pid, sig) == 0);
  const int code = c->finish(60);
  INFO("exit " << code << "; stderr: " << c->err << "; stdout: " << c->out());
  CHECK(code == 130);
  CHECK_THAT(c->err, Contains("lipbench: interrupted; no partial output was left"));
  const auto after = snapshot(out_dir);
  INFO("before " << names(before) << " after " << names(after));
  CHECK(after == before);  // no temp file or folder, the previous result untouched
}

std::function<bool(Child&)> when_progress(const std::string& label, int count, double timeout = 60) {
  return [label, count, timeout](Child& c) { return c.wait_for(progress_at_least(label, count), timeout); };
}

}  // namespace

TEST_CASE("reliability: interrupt: eval --json/--csv/--markdown keeps the previous results", "[reliability][interrupt]") {
  test::ScratchDir dir("int-eval");
  // 1500 sequences of 900 frames × 500 vertices at 30 fps: seconds of scoring on one thread.
  const EvalWorkload w = make_eval_workload(dir.path / "work", 1500, 500, 1800);
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/r.json") << "{\"previous\": true}\n";
  std::ofstream(dir / "out/r.csv") << "previous csv\n";
  const std::vector<std::string> args = {"eval", "--data", w.data, "--pred", w.pred, "--threads", "1", "--metrics",
                                         "lip_sync,lip_max,l2_face,velocity_error", "--json", dir / "out/r.json",
                                         "--csv", dir / "out/r.csv", "--markdown", dir / "out/r.md"};
  for (int sig : {SIGINT, SIGTERM}) interrupt_and_check(args, sig, dir.path / "out", when_progress("eval", 1));
}

TEST_CASE("reliability: interrupt: pack --force keeps the previous store", "[reliability][interrupt]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-pack");
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/store.h5") << "previous store";
  const std::vector<std::string> args = {"pack", "--data", mini, "--out", dir / "out/store.h5", "--force"};
  for (int sig : {SIGINT, SIGTERM}) interrupt_and_check(args, sig, dir.path / "out", when_progress("pack", 1));
}

TEST_CASE("reliability: interrupt: run --data --force keeps the previous prediction folder", "[reliability][interrupt]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-run-data");
  fs::create_directories(dir.path / "out/pred");
  std::ofstream(dir / "out/pred/previous.npy") << "previous prediction";
  // The train split: 40 sequences; the signal comes after the first has been written.
  const std::vector<std::string> args = {"run", "--model", kTinyModel, "--data", mini, "--split", "train",
                                         "--threads", "1", "--force", "--out", dir / "out/pred"};
  for (int sig : {SIGINT, SIGTERM}) interrupt_and_check(args, sig, dir.path / "out", when_progress("run", 1));
}

TEST_CASE("reliability: interrupt: run --audio keeps the previous prediction file", "[reliability][interrupt]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-run-single");
  // Four minutes of audio: about 5 s of forward pass on one thread of a 2-core machine (the
  // attention is quadratic in length), so the signal at 0.5 s of CPU time has a wide margin also
  // on a faster machine (one minute took 0.55 s here, and a CI machine finished it first).
  write_wav(dir / "long.wav", 240.0);
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/p.npy") << "previous prediction";
  const std::vector<std::string> args = {"run", "--model", kTinyModel, "--audio", dir / "long.wav", "--template",
                                         mini + "/template.ply", "--threads", "1", "--out", dir / "out/p.npy"};
  // No progress bar in single-file mode: wait until the forward pass is under way (the model
  // and the audio load in a few milliseconds of CPU).
  for (int sig : {SIGINT, SIGTERM})
    interrupt_and_check(args, sig, dir.path / "out", [](Child& c) { return c.wait_for_cpu(0.5, 60); });
}

TEST_CASE("reliability: interrupt: adapt keeps the previous model and log", "[reliability][interrupt]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-adapt");
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/a.safetensors") << "previous model";
  std::ofstream(dir / "out/a.safetensors.log.json") << "{\"previous\": true}\n";
  // A million epochs: the signal always arrives inside the training loop.
  const std::vector<std::string> args = {"adapt", "--model", kTinyModel, "--data", mini, "--subject", kTestSubject,
                                         "--refs", "3", "--epochs", "1000000,0", "--threads", "1", "--out",
                                         dir / "out/a.safetensors"};
  for (int sig : {SIGINT, SIGTERM})
    interrupt_and_check(args, sig, dir.path / "out", when_progress("adapt style", 2));
}

TEST_CASE("reliability: interrupt: a second signal stops at once and still removes the temporary file", "[reliability][interrupt]") {
  // A user who presses Ctrl-C twice gets the immediate exit of the handler (128 + signal), which
  // deletes the registered temps, even where the work looks at the flag only between stages (the
  // runner checks it after the feature extractor, after each encoder layer and every 256 decoder
  // steps). The two signals are sent back to back, so the second normally arrives first; should
  // the runner reach a check in between, the first one's orderly exit (130) is just as clean.
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-twice");
  write_wav(dir / "long.wav", 240.0);  // see the single-file test
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/p.npy") << "previous prediction";
  const auto before = snapshot(dir.path / "out");
  auto c = spawn({"run", "--model", kTinyModel, "--audio", dir / "long.wav", "--template", mini + "/template.ply",
                  "--threads", "1", "--out", dir / "out/p.npy"});
  REQUIRE(c->wait_for_cpu(0.5, 60));
  REQUIRE(::kill(c->pid, SIGINT) == 0);
  REQUIRE(::kill(c->pid, SIGTERM) == 0);
  const int code = c->finish(30);
  INFO(c->err);
  CHECK((code == 128 + SIGTERM || code == 128 + SIGINT));
  CHECK_THAT(c->err, Contains("lipbench: interrupted"));
  CHECK(snapshot(dir.path / "out") == before);
}

TEST_CASE("reliability: interrupt: a second signal during a folder output removes the temporary folder",
          "[reliability][interrupt]") {
  // `preprocess vocaset` writes `<out>.tmp-<pid>/` with the subfolders vertices_npy/ and wav/.
  // The process is stopped while both signals are sent, so both are pending when it continues and
  // the kernel runs both handlers before the work can see the flag: the second one to run exits at
  // once (128 + its signal, with the short message, not the orderly exit's "no partial output was
  // left"). That exit must remove the registered folder with everything in it.
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("int-twice-folder");
  fs::create_directories(dir.path / "out");
  std::ofstream(dir / "out/unrelated.txt") << "kept";
  const auto before = snapshot(dir.path / "out");
  auto c = spawn({"preprocess", "vocaset", "--raw", mini, "--out", dir / "out/ff"});
  REQUIRE(c->wait_for(progress_at_least("preprocess", 2), 60));  // files are in the subfolders now
  bool had_temp = false;
  for (const auto& e : fs::directory_iterator(dir.path / "out"))
    if (e.path().filename().string().rfind("ff.tmp-", 0) == 0) had_temp = !fs::is_empty(e.path() / "vertices_npy");
  REQUIRE(had_temp);
  REQUIRE(::kill(c->pid, SIGSTOP) == 0);
  REQUIRE(::kill(c->pid, SIGINT) == 0);
  REQUIRE(::kill(c->pid, SIGTERM) == 0);
  REQUIRE(::kill(c->pid, SIGCONT) == 0);
  const int code = c->finish(30);
  INFO("exit " << code << "; stderr: " << c->err);
  CHECK((code == 128 + SIGTERM || code == 128 + SIGINT));
  CHECK_THAT(c->err, Contains("lipbench: interrupted"));
  CHECK_THAT(c->err, !Contains("no partial output was left"));  // the handler's immediate exit
  const auto after = snapshot(dir.path / "out");
  INFO("before " << names(before) << " after " << names(after));
  CHECK(after == before);
}

}  // namespace LIPBENCH_UNITY_ID
