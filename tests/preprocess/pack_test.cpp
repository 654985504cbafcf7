// Tests of `lipbench pack` (preprocess/pack.hpp), run as a user runs it: the .h5 is checked with
// h5py against the raw files read by numpy/pickle/json, and `eval` on the .h5 must give exactly the
// metric values of `eval` on the folder.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

namespace fs = std::filesystem;
using namespace lipbench;
using Catch::Contains;

namespace {

const std::string kPy = LIPBENCH_PYTHON;

void ok(const test::RunResult& r) {
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
}

void synth(const std::string& out) { ok(test::lipbench("synth --preset tiny --out " + out + " -q")); }

void python(const test::ScratchDir& dir, const std::string& name, const std::string& script, const std::string& args) {
  { std::ofstream(dir / name) << script; }
  ok(test::run(kPy + " " + (dir / name) + " " + args));
}

nlohmann::json read_json(const std::string& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

size_t lines(const std::string& s) { return static_cast<size_t>(std::count(s.begin(), s.end(), '\n')); }

// Predictions at 30 fps: the ground truth [::2] plus seeded noise, read with numpy from the raw files.
const char* kPredScript = R"PY(
import os, pickle, sys
import numpy as np
raw, out = sys.argv[1], sys.argv[2]
os.makedirs(out)
idx = pickle.load(open(os.path.join(raw, "subj_seq_to_idx.pkl"), "rb"))
verts = np.load(os.path.join(raw, "data_verts.npy"), mmap_mode="r")
rng = np.random.default_rng(7)
for sub in idx:
    for seq in idx[sub]:
        rows = [r for _, r in sorted(idx[sub][seq].items())]
        g = np.asarray(verts[rows], np.float32)[::2]
        p = g + rng.normal(0, 0.001, g.shape).astype(np.float32)
        np.save(os.path.join(out, sub + "_" + seq + ".npy"), p.reshape(p.shape[0], -1).astype(np.float32))
)PY";

// The store read by h5py, checked against the raw files read by numpy, pickle and json.
const char* kCheckScript = R"PY(
import json, os, pickle, sys
import h5py
import numpy as np
raw, h5, layout = sys.argv[1], sys.argv[2], sys.argv[3]
fails = []
def check(c, what):
    if not c: fails.append(what)
def s(x):
    return x.decode() if isinstance(x, bytes) else str(x)
idx = pickle.load(open(os.path.join(raw, "subj_seq_to_idx.pkl"), "rb"))
audio = pickle.load(open(os.path.join(raw, "raw_audio_fixed.pkl"), "rb"), encoding="latin1")
tpl = pickle.load(open(os.path.join(raw, "templates.pkl"), "rb"), encoding="latin1")
verts = np.load(os.path.join(raw, "data_verts.npy"), mmap_mode="r")
V = verts.shape[1]
with h5py.File(h5, "r") as f:
    check(s(f.attrs["format"]) == "lipbench-store", "format attribute")
    check(s(f.attrs["layout"]) == layout, "layout attribute %s" % s(f.attrs["layout"]))
    check(float(f.attrs["fps"]) == 60.0, "fps attribute")
    check(sorted(f["sequences"].keys()) == sorted(idx.keys()), "subjects")
    n = 0
    for sub in idx:
        check(sorted(f["sequences"][sub].keys()) == sorted(idx[sub].keys()), "sentences of " + sub)
        for seq in idx[sub]:
            n += 1
            g = f["sequences"][sub][seq]
            rows = [r for _, r in sorted(idx[sub][seq].items())]
            v = g["vertices"]
            check(v.dtype == np.float32 and v.shape == (len(rows), V, 3), sub + seq + " vertices shape")
            check(np.array_equal(v[()], verts[rows]), sub + seq + " vertices differ")
            check(float(g.attrs["fps"]) == 60.0, sub + seq + " fps")
            a = audio[sub][seq]
            check(int(g.attrs["sample_rate"]) == a["sample_rate"], sub + seq + " sample_rate")
            check(g["audio"].dtype == np.float32, sub + seq + " audio dtype")
            check(np.array_equal(g["audio"][()], a["audio"].astype(np.float32) / 32768), sub + seq + " audio differs")
    check(n == sum(len(idx[k]) for k in idx), "sequence count")
    check(sorted(f["templates"].keys()) == sorted(tpl.keys()), "templates")
    for k in tpl:
        # float64 when the pickle's values need it (templates keep their precision), else float32
        exp = np.asarray(tpl[k])
        want = exp if (exp.astype(np.float32).astype(exp.dtype) != exp).any() else exp.astype(np.float32)
        got = f["templates"][k][()]
        check(got.dtype == want.dtype and np.array_equal(got, want), "template " + k)
    rj = json.load(open(os.path.join(raw, "regions.json")))
    check(sorted(f["regions"].keys()) == sorted(rj["regions"].keys()), "region names")
    for k, ids in rj["regions"].items():
        check(np.array_equal(f["regions"][k][()], np.unique(np.asarray(ids))), "region " + k)
        check(f["regions"][k].dtype == np.int32, "region dtype " + k)
    check(list(f["regions"].attrs["lip_pair"]) == [rj["lip_pair"]["upper"], rj["lip_pair"]["lower"]], "lip pair")
    header = open(os.path.join(raw, "template.ply"), "rb").read(2000).split(b"end_header")[0].decode("ascii")
    nf = int([l for l in header.splitlines() if l.startswith("element face")][0].split()[2])
    check(f["mesh"]["faces"].shape == (nf, 3) and f["mesh"]["faces"].dtype == np.int32, "faces")
    check(int(f["mesh"]["faces"][()].max()) < V, "face indices")
    sj = json.load(open(os.path.join(raw, "splits.json")))
    check(sorted(f["splits"].keys()) == sorted(sj.keys()), "split names")
    for name, rule in sj.items():
        exp = set()
        for sub in idx:
            if sub not in rule["subjects"]: continue
            for seq in idx[sub]:
                k = int("".join(c for c in seq if c.isdigit()))
                if rule["sentences"][0] <= k <= rule["sentences"][1]: exp.add(sub + "_" + seq)
        got = set(s(x) for x in f["splits"][name][()])
        check(got == exp, "split %s: %s vs %s" % (name, sorted(got), sorted(exp)))
print("\n".join(fails))
sys.exit(1 if fails else 0)
)PY";

}  // namespace

TEST_CASE("pack writes every part of the dataset into the store (checked with h5py)", "[preprocess][pack]") {
  test::ScratchDir dir("pack");
  synth(dir / "raw");
  auto r = test::lipbench("pack --data " + (dir / "raw") + " --out " + (dir / "raw.h5"));
  ok(r);
  CHECK(r.err.empty());
  CHECK_THAT(r.out, Contains("vocaset_raw") && Contains("8 sequences") && Contains("4 subjects") && Contains("splits:"));
  python(dir, "check.py", kCheckScript, (dir / "raw") + " " + (dir / "raw.h5") + " vocaset_raw");
  // the same from the FaceFormer layout made by preprocess
  ok(test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ff") + " -q"));
  ok(test::lipbench("pack --data " + (dir / "ff") + " --out " + (dir / "ff.h5") + " -q"));
  python(dir, "check.py", kCheckScript, (dir / "raw") + " " + (dir / "ff.h5") + " faceformer");
  CHECK(!test::has_temp_sibling(dir.path / "ff.h5"));
}

TEST_CASE("eval on the packed .h5 gives exactly the metrics of eval on the folder", "[preprocess][pack][eval]") {
  test::ScratchDir dir("pack-eval");
  synth(dir / "raw");
  python(dir, "pred.py", kPredScript, (dir / "raw") + " " + (dir / "pred"));
  ok(test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ff") + " -q"));
  ok(test::lipbench("pack --data " + (dir / "raw") + " --out " + (dir / "raw.h5") + " -q"));
  ok(test::lipbench("pack --data " + (dir / "ff") + " --out " + (dir / "ff.h5") + " -q"));
  std::map<std::string, nlohmann::json> res;
  for (const std::string d : {"raw", "raw.h5", "ff", "ff.h5"}) {
    ok(test::lipbench("eval --data " + (dir / d) + " --pred " + (dir / "pred") + " --json " + (dir / (d + ".json")) +
                      " --quiet"));
    res[d] = read_json(dir / (d + ".json"));
  }
  const nlohmann::json& base = res["raw"];
  REQUIRE(base["metrics"].size() >= 5);
  REQUIRE(base["sequences"].size() == 8);
  for (const std::string d : {"raw.h5", "ff", "ff.h5"}) {
    INFO(d);
    const nlohmann::json& j = res[d];
    REQUIRE(j["metrics"].size() == base["metrics"].size());
    for (auto& [name, m] : base["metrics"].items()) {
      INFO(name);
      CHECK(j["metrics"][name]["value"] == m["value"]);  // exact
      nlohmann::json ra = j["metrics"][name].value("region", nlohmann::json()), rb = m.value("region", nlohmann::json());
      if (ra.is_object()) ra.erase("source");  // the folder's own path differs, the rest must not
      if (rb.is_object()) rb.erase("source");
      CHECK(ra == rb);
    }
    REQUIRE(j["sequences"].size() == base["sequences"].size());
    for (size_t i = 0; i < base["sequences"].size(); ++i) {
      CHECK(j["sequences"][i]["id"] == base["sequences"][i]["id"]);
      CHECK(j["sequences"][i]["frames"] == base["sequences"][i]["frames"]);
      CHECK(j["sequences"][i]["metrics"] == base["sequences"][i]["metrics"]);
    }
  }
  CHECK(res["raw.h5"]["data"]["layout"] == "h5");
}

TEST_CASE("pack: bad input is one line naming the file, and nothing is left", "[preprocess][pack]") {
  test::ScratchDir dir("pack-bad");
  synth(dir / "raw");
  ok(test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ff") + " -q"));

  auto r = test::lipbench("pack --data " + (dir / "nope") + " --out " + (dir / "a.h5"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(dir / "nope"));
  CHECK(lines(r.err) == 1);
  CHECK(!fs::exists(dir.path / "a.h5"));

  // a garbled sequence file of the FaceFormer layout
  fs::copy(dir.path / "ff", dir.path / "ff-bad", fs::copy_options::recursive);
  fs::path victim;
  for (const auto& e : fs::directory_iterator(dir.path / "ff-bad/vertices_npy")) victim = e.path();
  fs::resize_file(victim, fs::file_size(victim) - 100);
  r = test::lipbench("pack --data " + (dir / "ff-bad") + " --out " + (dir / "b.h5"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(victim.string() + ":"));
  CHECK(lines(r.err) == 1);
  CHECK(!fs::exists(dir.path / "b.h5"));
  CHECK(!test::has_temp_sibling(dir.path / "b.h5"));

  // a garbled index pickle of the raw layout
  fs::copy(dir.path / "raw", dir.path / "raw-bad", fs::copy_options::recursive);
  { std::ofstream(dir / "raw-bad/subj_seq_to_idx.pkl", std::ios::trunc) << "garbage"; }
  r = test::lipbench("pack --data " + (dir / "raw-bad") + " --out " + (dir / "c.h5"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(dir / "raw-bad/subj_seq_to_idx.pkl"));
  CHECK(lines(r.err) == 1);
  CHECK(!fs::exists(dir.path / "c.h5"));

  // an existing output needs --force
  { std::ofstream(dir / "d.h5") << "old"; }
  r = test::lipbench("pack --data " + (dir / "raw") + " --out " + (dir / "d.h5"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(dir / "d.h5") && Contains("--force"));
  ok(test::lipbench("pack --data " + (dir / "raw") + " --out " + (dir / "d.h5") + " --force -q"));
  CHECK(fs::file_size(dir.path / "d.h5") > 1000);
  // and never the input itself
  r = test::lipbench("pack --data " + (dir / "d.h5") + " --out " + (dir / "d.h5") + " --force");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("input"));
}

TEST_CASE("pack: external sequences need --data-fps and are stored as <subject>_<sentence>", "[preprocess][pack]") {
  test::ScratchDir dir("pack-ext");
  synth(dir / "raw");
  ok(test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ff") + " -q"));
  const fs::path ext = dir.path / "actor";
  fs::create_directories(ext);
  fs::copy_file(dir.path / "raw/template.ply", ext / "template.ply");
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir.path / "ff/vertices_npy")) {
    if (n == 2) break;
    fs::copy_file(e.path(), ext / ("take" + std::to_string(++n) + ".npy"));
  }
  auto r = test::lipbench("pack --data " + ext.string() + " --out " + (dir / "e.h5"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--data-fps"));
  CHECK(!fs::exists(dir.path / "e.h5"));
  r = test::lipbench("pack --data " + ext.string() + " --out " + (dir / "e.h5") + " --data-fps 60");
  ok(r);
  CHECK_THAT(r.out, Contains("2 sequences") && Contains("renamed"));
  const char* script = R"PY(
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    assert sorted(f["sequences"].keys()) == ["actor"], list(f["sequences"].keys())
    assert sorted(f["sequences"]["actor"].keys()) == ["take1", "take2"]
    assert float(f.attrs["fps"]) == 60.0
    assert f["mesh"]["faces"].shape[1] == 3
)PY";
  python(dir, "ext.py", script, dir / "e.h5");
}

}  // namespace LIPBENCH_UNITY_ID
