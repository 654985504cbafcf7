// BIWI end to end, run as a user runs it: `preprocess biwi` against tools/biwi_process.py (a numpy
// port of CodeTalker's BIWI/data_preprocess), `eval --split test-a` against the LVE/FDD of
// CodeTalker's main/cal_metric.py (tools/fixtures/biwi_fixtures.py), and `synth --preset biwi-mini`
// through inspect, leaderboard with the baselines, and plot.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

namespace fs = std::filesystem;
using namespace lipbench;
using Catch::Contains;

namespace {


// Compares lipbench's output folder with the numpy port's, file for file.
const char* kCompare = R"PY(
import os, pickle, sys, wave
import numpy as np
out, exp, raw, dtype = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
names = sorted(os.listdir(os.path.join(exp, "vertices_npy")))
assert names == ["F2_e01.npy", "F2_e37.npy", "M3_e02.npy"], names
assert sorted(os.listdir(os.path.join(out, "vertices_npy"))) == names
for n in names:
    a = np.load(os.path.join(out, "vertices_npy", n)); b = np.load(os.path.join(exp, "vertices_npy", n))
    assert a.dtype == np.dtype(dtype), (n, a.dtype)
    assert a.shape == b.shape, (n, a.shape, b.shape)
    if dtype == "float32":
        assert np.array_equal(a, b.astype(np.float32)) or np.max(np.abs(a - b)) <= 1e-7 * np.max(np.abs(b)), n
    else:
        err = np.max(np.abs(a - b)) / np.max(np.abs(b))
        assert err < 1e-12, (n, err)
        assert not np.allclose(a, 0)
ta = pickle.load(open(os.path.join(out, "templates.pkl"), "rb"), encoding="latin1")
tb = pickle.load(open(os.path.join(exp, "templates.pkl"), "rb"))
assert sorted(ta) == sorted(tb) == ["F2", "M3"], sorted(ta)
for k in tb:
    assert ta[k].shape == tb[k].shape == (30, 3) and ta[k].dtype == np.float64
    assert np.max(np.abs(ta[k] - tb[k])) / np.max(np.abs(tb[k])) < 1e-12, k
def pcm(p):
    w = wave.open(p, "rb"); return w.getframerate(), w.getnchannels(), w.getsampwidth(), w.readframes(w.getnframes())
assert sorted(os.listdir(os.path.join(out, "wav"))) == ["F2_e01.wav", "F2_e37.wav"]
r, c, s, data = pcm(os.path.join(out, "wav", "F2_e01.wav"))
assert (r, c, s) == (44100, 1, 2)
assert data == pcm(os.path.join(raw, "videos", "F2_e01.wav"))[3]  # 44.1 kHz int16: unchanged
r, c, s, data = pcm(os.path.join(out, "wav", "F2_e37.wav"))
assert (r, c, s) == (44100, 1, 2) and abs(len(data) // 2 - 4410) <= 2, len(data)
assert open(os.path.join(out, "regions", "lve.txt")).read() == "1, 2, 3"
print("ok")
)PY";

}  // namespace

TEST_CASE("preprocess biwi: CodeTalker's rotation, centring and area scaling, as the numpy port computes them",
          "[preprocess][biwi]") {
  const std::string raw = test::fixture("biwi/raw"), exp = test::fixture("biwi/raw_expected");
  test::require_fixture(raw);
  test::require_fixture(exp);
  test::ScratchDir dir("biwi-pre");
  auto r = test::lipbench("preprocess biwi --raw " + raw + " --out " + (dir / "BIWI"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("2 templates, 3 vertex sequences (9 frames at 25 fps, V = 30), 2 wavs"));
  test::run_python_check(dir, kCompare, (dir / "BIWI") + " " + exp + " " + raw + " float64");

  auto f = test::lipbench("preprocess biwi -q --float32 --raw " + raw + " --out " + (dir / "B32"));
  INFO(f.err);
  REQUIRE(f.exit_code == 0);
  CHECK(f.out.empty());
  test::run_python_check(dir, kCompare, (dir / "B32") + " " + exp + " " + raw + " float32");
  // The output is a BIWI folder lipbench reads back (layout from the names, 25 fps).
  auto i = test::lipbench("inspect " + (dir / "B32") + " --json");
  REQUIRE(i.exit_code == 0);
  const auto j = nlohmann::json::parse(i.out);
  CHECK(j["layout"] == "biwi");
  CHECK(j["fps"] == 25);
}

TEST_CASE("preprocess biwi: a missing frame or a short .vl is one line naming the file, exit 2, nothing written",
          "[preprocess][biwi]") {
  const std::string raw = test::fixture("biwi/raw");
  test::require_fixture(raw);
  test::ScratchDir dir("biwi-bad");
  fs::copy(raw, dir.path / "raw", fs::copy_options::recursive);
  fs::remove(dir.path / "raw" / "faces" / "F2" / "e01" / "frame_002.vl");
  auto r = test::lipbench("preprocess biwi --raw " + (dir / "raw") + " --out " + (dir / "out"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("e01") && Contains("no frame_002.vl"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir.path / "out"));
  CHECK_FALSE(test::has_temp_sibling(dir.path / "out"));

  fs::remove_all(dir.path / "raw");
  fs::copy(raw, dir.path / "raw", fs::copy_options::recursive);
  fs::resize_file(dir.path / "raw" / "faces" / "M3" / "e02" / "frame_001.vl", 100);
  r = test::lipbench("preprocess biwi --raw " + (dir / "raw") + " --out " + (dir / "out"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("frame_001.vl") && Contains("header says 30 vertices (364 bytes) but the file has 100 bytes"));
  CHECK_FALSE(fs::exists(dir.path / "out"));

  fs::remove(dir.path / "raw" / "rigid_scans" / "M3.obj");
  r = test::lipbench("preprocess biwi --raw " + (dir / "raw") + " --out " + (dir / "out"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("M3.obj") && Contains("template of subject 'M3'"));
}

TEST_CASE("eval on BIWI: --split test-a, 25 fps both sides, prediction cut to the ground truth, CodeTalker's LVE and FDD",
          "[preprocess][biwi][eval]") {
  const std::string data = test::fixture("biwi/BIWI"), pred = test::fixture("biwi/pred");
  test::require_fixture(data);
  test::require_fixture(pred);
  const nlohmann::json exp = test::read_json(test::fixture("biwi/expected.json"));
  test::ScratchDir dir("biwi-eval");
  auto r = test::lipbench("eval --data " + data + " --pred " + pred + " --split test-a --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = test::read_json(dir / "r.json");
  CHECK(j["data"]["layout"] == "biwi");
  CHECK(j["data"]["fps"] == 25);
  CHECK(j["pred"]["fps"] == 25);
  CHECK(j["metrics"]["lve_codetalker"]["value"].get<double>() == Approx(exp["lve_codetalker"].get<double>()).epsilon(1e-9));
  CHECK(j["metrics"]["fdd_codetalker"]["value"].get<double>() == Approx(exp["fdd_codetalker"].get<double>()).epsilon(1e-9));
  CHECK(j["metrics"]["fdd_codetalker"]["region"]["name"] == "upper_face");
  CHECK(j["metrics"]["lve_codetalker"]["region"]["size"] == 5);
  CHECK_FALSE(j["metrics"].contains("lip_sync"));
  CHECK_THAT(j["warnings"].dump(), Contains("lip_sync skipped"));
  REQUIRE(j["sequences"].size() == 5);
  int64_t frames = 0;
  for (const auto& s : j["sequences"]) {
    CHECK(s["frames_dropped"] == 2);
    frames += s["frames"].get<int64_t>();
  }
  CHECK(frames == exp["frames"].get<int64_t>());
  CHECK(j["coverage"]["expected"] == 5);

  // Asked for by name, lip_sync needs a lip pair: an error, not a skip.
  auto ls = test::lipbench("eval --data " + data + " --pred " + pred + " --split test-a --metrics lip_sync");
  CHECK(ls.exit_code == 2);
  CHECK_THAT(ls.err, Contains("no lip pair"));
  // With one it is scored.
  auto lp = test::lipbench("eval --data " + data + " --pred " + pred + " --split test-a --lip-pair 4,9 --json " + (dir / "p.json"));
  REQUIRE(lp.exit_code == 0);
  CHECK(test::read_json(dir / "p.json")["metrics"].contains("lip_sync"));
  // A 30 fps claim against 25 fps ground truth is refused (the frame-rate sanity check names 25).
  auto f30 = test::lipbench("eval --data " + data + " --pred " + pred + " --split test-a --pred-fps 30");
  CHECK(f30.exit_code == 2);
  CHECK_THAT(f30.err, Contains("try --pred-fps 25"));
}

TEST_CASE("synth --preset biwi-mini: BIWI's layout, inspect, leaderboard --split test-a with the baselines, plot",
          "[preprocess][biwi][slow][unsanitized]") {
  test::ScratchDir dir("biwi-mini");
  const std::string data = dir / "BIWI";
  auto s = test::lipbench("synth --preset biwi-mini --out " + data);
  INFO(s.err);
  REQUIRE(s.exit_code == 0);
  CHECK_THAT(s.out, Contains("3 subjects, 9 sequences") && Contains("at 25 fps") && Contains("V = 23370"));
  uint64_t bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(data))
    if (e.is_regular_file()) bytes += e.file_size();
  CHECK(bytes < 60u * 1000 * 1000);
  CHECK(fs::exists(fs::path(data) / "regions" / "lve.txt"));
  CHECK(fs::exists(fs::path(data) / "regions" / "fdd.txt"));
  CHECK(fs::exists(fs::path(data) / "templates.pkl"));
  CHECK(fs::exists(fs::path(data) / "wav" / "F2_e37.wav"));

  // Deterministic: the same seed gives byte-identical files.
  auto s2 = test::lipbench("synth --preset biwi-mini -q --seed 1 --out " + (dir / "again"));
  REQUIRE(s2.exit_code == 0);
  size_t compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(data)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), data);
    INFO(rel.string());
    CHECK(test::slurp(e.path().string()) == test::slurp((dir.path / "again" / rel).string()));
    ++compared;
  }
  CHECK(compared == 9 + 9 + 5);  // npy, wav, templates.pkl, lve.txt, fdd.txt, BIWI.ply, synth.json

  auto i = test::lipbench("inspect " + data + " --json");
  REQUIRE(i.exit_code == 0);
  const auto ij = nlohmann::json::parse(i.out);
  CHECK(ij["layout"] == "biwi");
  CHECK(ij["vertices"] == 23370);
  CHECK(ij["splits"]["test-a"] == 2);
  CHECK(ij["splits"]["test-b"] == 1);
  CHECK(ij["splits"]["train"] == 4);
  CHECK(ij["audio"]["sequences_with_audio"] == 9);

  // The npy files are what numpy reads: (T, 70110) float32; lve.txt parses with CodeTalker's split(", ").
  test::run_python_check(dir, R"PY(
import os, sys
import numpy as np
d = sys.argv[1]
names = sorted(os.listdir(os.path.join(d, "vertices_npy")))
assert len(names) == 9, names
for n in names:
    a = np.load(os.path.join(d, "vertices_npy", n))
    assert a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 70110 and a.shape[0] > 5, (n, a.shape)
lips = [int(i) for i in open(os.path.join(d, "regions", "lve.txt")).read().split(", ")]
upper = [int(i) for i in open(os.path.join(d, "regions", "fdd.txt")).read().split(", ")]
assert 0 < len(lips) < 23370 and 0 < len(upper) < 23370 and max(lips + upper) < 23370
)PY",
         data);

  auto lb = test::lipbench("leaderboard --data " + data + " --split test-a --methods static,mean,ridge,retrieval --out " +
                           (dir / "lb"));
  INFO(lb.err);
  REQUIRE(lb.exit_code == 0);
  const auto lj = test::read_json(dir / "lb/leaderboard.json");
  REQUIRE(lj["methods"].size() == 4);
  for (const auto& m : lj["methods"]) {
    INFO(m["name"]);
    CHECK(m["sequences"] == 2);
    CHECK(m["summary"].contains("lve_codetalker"));
    CHECK(m["summary"].contains("fdd_codetalker"));
  }
  // static predicts the template: its FDD is the ground truth's own upper-face motion (> 0).
  const auto st = test::read_json(dir / "lb/static.json");
  CHECK(st["pred"]["fps"] == 25);
  CHECK(st["metrics"]["fdd_codetalker"]["value"].get<double>() > 0);

  const auto synth = test::read_json(data + "/synth.json");
  const std::string pair = std::to_string(synth["lip_pair"]["upper"].get<int>()) + "," +
                           std::to_string(synth["lip_pair"]["lower"].get<int>());
  auto p = test::lipbench("plot lip-distance --data " + data + " --pred " + (dir / "lb/work/ridge_test-a") +
                          " --sequence F2_e37 --lip-pair " + pair + " --csv " + (dir / "c.csv") + " --out " + (dir / "p.png"));
  INFO(p.err);
  if (!LIPBENCH_HAS_RENDERER) {  // -DLIPBENCH_RENDER=OFF (the sanitized tree): one line, exit 2, nothing written
    CHECK(p.exit_code == 2);
    CHECK_THAT(p.err, Contains("this build of lipbench has no renderer"));
    CHECK_FALSE(fs::exists(dir.path / "c.csv"));
    return;
  }
  REQUIRE(p.exit_code == 0);
  CHECK_THAT(p.out, Contains("at 25 fps"));
  CHECK(fs::file_size(dir.path / "p.png") > 1000);
}

}  // namespace LIPBENCH_UNITY_ID
