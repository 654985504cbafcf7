// `lipbench eval` on `synth --preset mead-mini` (3D MEAD's FLAME parameters, --flame-model): against
// its own vertices (every error exactly 0), against numpy's conversion (tools/mead_to_vertices.py:
// within 1e-6 m), against a perturbed prediction with the per-emotion and per-intensity breakdown
// computed by numpy; and the exit-2 refusals. Not in the sanitized pass (test_mead): the FLAME
// conversion of 5023 vertices is slow under ASan; the io and preprocess refusals are there.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "io/dataset_loader.hpp"
#include "io/flame_model.hpp"
#include "io/npy.hpp"
#include "preprocess/mead_layout.hpp"
#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

/// A value as the report prints it (6 significant digits, reports/tables.cpp format_value).
std::string reports_value(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, v != 0 && (std::abs(v) < 1e-3 || std::abs(v) >= 1e6) ? "%.5e" : "%.6g", v);
  return buf;
}

/// mead-mini's test split as vertices, converted by lipbench's own FLAME layer (in-process).
void write_exact_predictions(const std::string& data, const fs::path& out, int* count) {
  const io::FlameModel m = io::read_flame_model(data + "/generic_model.npz");
  io::LoadOptions o;
  o.flame_model = &m;
  const Dataset d = io::load_dataset(data, o);
  fs::create_directories(out);
  *count = 0;
  for (const auto& id : io::split_ids(d, "test")) {
    const VertexArray v = preprocess::mead_vertices(m, d.sequences.at(id).source);
    const std::vector<float> buf = v.to_vector();
    io::write_npy((out / (id + ".npy")).string(), buf.data(), {v.frames, v.vertices, 3});
    ++*count;
  }
}

const char* const kPerturbAndScore = R"(
import json, os, sys
import numpy as np
src, dst, regions, out = sys.argv[1:5]
lips = np.array(sorted(set(json.load(open(regions))["regions"]["lips"])))
EMO = ["neutral", "happy", "sad", "surprised", "fear", "disgusted", "angry", "contempt"]
INT = ["level_1", "level_2", "level_3"]
os.makedirs(dst, exist_ok=True)
rng = np.random.RandomState(26)
per = {}
for f in sorted(os.listdir(src)):
    g = np.load(os.path.join(src, f)).astype(np.float64)
    p = (g + rng.normal(0, 1e-3, g.shape)).astype(np.float32)
    np.save(os.path.join(dst, f), p)
    e = np.linalg.norm(p.astype(np.float64) - g, axis=2)            # (T, V) metres
    k = f[:-4].split("_")
    per[f[:-4]] = {"emotion": EMO[int(k[2])], "intensity": INT[int(k[3])],
                   "lip_max": np.mean(np.max(e[:, lips], axis=1)) * 1000,  # METRICS.md lip_max
                   "l2_face": np.mean(e) * 1000,                            # l2_face
                   "lve_frames": list(np.max(e[:, lips] ** 2, axis=1))}     # lve_codetalker, pooled
res = {}
for kind in ("emotion", "intensity"):
    res[kind] = {}
    for name in sorted(set(v[kind] for v in per.values())):
        s = [v for v in per.values() if v[kind] == name]
        res[kind][name] = {"sequences": len(s), "lip_max": float(np.mean([v["lip_max"] for v in s])),
                           "l2_face": float(np.mean([v["l2_face"] for v in s])),
                           "lve_codetalker": float(np.mean(np.concatenate([v["lve_frames"] for v in s])))}
json.dump(res, open(out, "w"))
)";

TEST_CASE("3D MEAD eval: mead-mini against itself, numpy's conversion and a perturbed prediction, by emotion and intensity",
          "[cli][mead]") {
  const std::string data = test::synth_dataset("mead-mini");
  const std::string model = data + "/generic_model.npz";
  REQUIRE(fs::exists(model));
  test::ScratchDir dir("mead_eval");
  int n = 0;
  write_exact_predictions(data, dir / "exact", &n);
  REQUIRE(n == 20);  // M003 and W009: neutral 037, happy/sad/angry × 3 levels on 028

  // 1. Its own vertices: every error exactly 0, by emotion and intensity too.
  const nlohmann::json self = test::eval_json(dir, "--data " + data + " --pred " + (dir / "exact") + " --flame-model " + model + " --split test");
  CHECK(self["data"]["layout"] == "3dmead");
  CHECK(self["data"]["params"]["layout"] == "3dmead");
  CHECK(self["data"]["params"]["width"] == 403);
  CHECK(self["data"]["flame_model"]["sha256"] == test::hashlib_sha256(model));
  REQUIRE(self["sequences"].size() == 20);
  int zeros = 0;
  for (const auto& [name, m] : self["metrics"].items()) {
    INFO(name);
    if (name == "fdd_codetalker" || !m["value"].is_number()) continue;  // a difference of stds: 0 too, but signed
    CHECK(m["value"].get<double>() == 0.0);
    ++zeros;
  }
  CHECK(zeros >= 10);
  const nlohmann::json& b = self["breakdown"];
  REQUIRE(b["emotion"].size() == 4);
  CHECK(b["emotion"]["neutral"]["sequences"] == 2);
  CHECK(b["emotion"]["happy"]["sequences"] == 6);
  CHECK(b["emotion"]["angry"]["code"] == 6);
  REQUIRE(b["intensity"].size() == 3);
  CHECK(b["intensity"]["level_1"]["sequences"] == 8);
  CHECK(b["intensity"]["level_3"]["sequences"] == 6);
  CHECK(b["emotion_intensity"]["sad/level_2"]["sequences"] == 2);
  for (const auto& [kind, groups] : b.items()) {
    if (!groups.is_object()) continue;
    for (const auto& [g, v] : groups.items()) CHECK(v["metrics"]["lip_max"].get<double>() == 0.0);
  }

  // 2. numpy's conversion (float64) is within float32 rounding of lipbench's (FLAME parity: 1e-6 m)
  {
    auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/mead_to_vertices.py --data " + data +
                       " --flame-model " + model + " --out " + (dir / "numpy") +
                       " --ids M003_028_1_0,M003_037_0_0,W009_028_6_2,W009_028_2_1");  // 4 of the 20 (numpy is slow)
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const nlohmann::json np = test::eval_json(dir, "--data " + data + " --pred " + (dir / "numpy") + " --flame-model " + model +
                                                       " --split test --metrics lve_meshtalk,mve");
    CHECK(np["metrics"]["lve_meshtalk"]["value"].get<double>() < 1e-6);
    CHECK(np["metrics"]["mve"]["value"].get<double>() < 1e-6);
  }

  // 3. A perturbed prediction: the breakdown against numpy's per-group aggregation
  test::run_python_check(dir, kPerturbAndScore,
                         (dir / "exact") + " " + (dir / "noisy") + " " + data + "/regions.json " + (dir / "expected.json"));
  const nlohmann::json want = test::read_json(dir / "expected.json");
  const nlohmann::json got = test::eval_json(dir, "--data " + data + " --pred " + (dir / "noisy") + " --flame-model " + model +
                                                      " --split test --metrics lip_max,l2_face,lve_codetalker --threads 3");
  int groups = 0;
  for (const char* kind : {"emotion", "intensity"})
    for (const auto& [g, w] : want[kind].items()) {
      INFO(kind << " " << g);
      const nlohmann::json& x = got["breakdown"][kind][g];
      CHECK(x["sequences"] == w["sequences"]);
      for (const char* metric : {"lip_max", "l2_face", "lve_codetalker"})
        CHECK(x["metrics"][metric].get<double>() == Approx(w[metric].get<double>()).epsilon(1e-9));
      ++groups;
    }
  CHECK(groups == 7);
  // the printed summary has the table, and so has the report
  auto r = test::lipbench("eval --data " + data + " --pred " + (dir / "noisy") + " --flame-model " + model +
                          " --split test --metrics lip_max --json " + (dir / "noisy.json"));
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("by emotion and intensity:") && Contains("emotion    happy          6") &&
                        Contains("intensity  level_1        8"));
  auto rep = test::lipbench("report --results " + (dir / "noisy.json") + " --out " + (dir / "report"));
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  const std::string md = test::slurp((dir / "report") + "/report.md");
  const double happy = got["breakdown"]["emotion"]["happy"]["metrics"]["lip_max"].get<double>();
  // shards and merge: the merged result has the unsharded breakdown
  for (const char* k : {"1", "2"}) {
    auto sh = test::lipbench("eval --data " + data + " --pred " + (dir / "noisy") + " --flame-model " + model +
                             " --split test --metrics lip_max,l2_face,lve_codetalker --shard " + k + "/2 --quiet --json " +
                             (dir / ("shard" + std::string(k) + ".json")));
    INFO(sh.err);
    REQUIRE(sh.exit_code == 0);
  }
  auto mg = test::lipbench("merge " + (dir / "shard1.json") + " " + (dir / "shard2.json") + " --json " + (dir / "merged.json") +
                           " --quiet");
  INFO(mg.err);
  REQUIRE(mg.exit_code == 0);
  CHECK(test::read_json(dir / "merged.json")["breakdown"] == got["breakdown"]);
  CHECK_THAT(md, Contains("## By emotion and intensity") && Contains("| noisy | emotion | happy | 6 | " + reports_value(happy)) &&
                     Contains("| noisy | intensity | level_3 | 6 |"));
  CHECK_THAT(test::slurp((dir / "report") + "/report.html"), Contains("<h2>By emotion and intensity</h2>") &&
                                                                 Contains("<td>emotion</td><td>happy</td><td class=\"num\">6</td>"));
}

TEST_CASE("3D MEAD eval: FLAME-parameter predictions (--pred-params 3dmead) of the ground truth's own parameters score 0",
          "[cli][mead][params]") {
  // Both sides are parameters: the ground truth through the 3D MEAD layout, the predictions
  // (ProbTalk3D's own param/*.npy files) through --pred-params, with one model read once. The same
  // parameters through the same layer must give the same vertices: every error exactly 0, and the
  // JSON names both conversions.
  const std::string data = test::synth_dataset("mead-mini");
  test::ScratchDir dir("mead-params");
  const std::string out = dir / "e.json";
  auto r = test::lipbench("eval --data " + data + " --flame-model " + data + "/generic_model.npz --pred " + data +
                          "/param --pred-params 3dmead --split test --quiet --json " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = test::read_json(out);
  REQUIRE(j["sequences"].size() == 20);
  for (const auto& [name, m] : j["metrics"].items()) {
    INFO(name);
    CHECK(m["value"].get<double>() == 0.0);
  }
  CHECK(j["pred"]["params"]["layout"] == "3dmead");
  CHECK(j["pred"]["params"]["flame_model"]["sha256"] == j["data"]["flame_model"]["sha256"]);
  CHECK(j["breakdown"]["emotion"].size() == 4);
}

TEST_CASE("3D MEAD eval --protocol probtalk3d converts the ground truth as evaluation.py: zero shape, 50 expressions",
          "[cli][mead][params][protocol]") {
  // numpy writes the parameters evaluation.py's conversion keeps (shape columns 0:300 and the
  // expressions 350:400 zeroed, as its lines 174, 192-194 do): under the preset they are the ground
  // truth exactly (every metric 0); without it (param_to_vert.py's conversion) they are not.
  const std::string data = test::synth_dataset("mead-mini");
  test::ScratchDir dir("mead-probtalk3d-gt");
  test::run_python_check(dir, R"(
import os, sys
import numpy as np
src, dst = sys.argv[1:3]
os.makedirs(dst)
for f in sorted(os.listdir(src)):
    p = np.load(os.path.join(src, f))
    p[..., 0:300] = 0
    p[..., 350:400] = 0
    np.save(os.path.join(dst, f), p)
)",
                         data + "/param " + (dir / "pred"));
  const std::string common = "eval --data " + data + " --flame-model " + data + "/generic_model.npz --pred " + (dir / "pred") +
                             " --pred-params 3dmead --split test --quiet --region lips=" + data +
                             "/regions/lve.txt --region upper_face=" + data + "/regions/fdd.txt --json ";
  auto r = test::lipbench(common + (dir / "p.json") + " --protocol probtalk3d");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = test::read_json(dir / "p.json");
  REQUIRE(j["metrics"].size() == 3);
  for (const auto& [name, m] : j["metrics"].items()) {
    INFO(name);
    CHECK(m["value"].get<double>() == 0.0);
  }
  CHECK_THAT(j["data"]["params"]["source"].get<std::string>(), Contains("evaluation.py"));
  auto d = test::lipbench(common + (dir / "d.json") + " --metrics mve_pooled");
  REQUIRE(d.exit_code == 0);
  const auto k = test::read_json(dir / "d.json");
  CHECK(k["metrics"]["mve_pooled"]["value"].get<double>() > 1e-4);
  CHECK_THAT(k["data"]["params"]["source"].get<std::string>(), Contains("param_to_vert.py"));
}

TEST_CASE("3D MEAD eval: refusals are one line, exit 2 (no model, bad code, bad width, NaN)", "[cli][mead]") {
  const std::string data = test::synth_dataset("mead-mini");
  test::require_fixture(test::fixture("mead/bad.json"));
  test::ScratchDir dir("mead_refuse");
  fs::create_directories(dir / "pred");
  auto r = test::lipbench("eval --data " + data + " --pred " + (dir / "pred"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--flame-model: ") && Contains("holds FLAME parameters") && Contains("pass --flame-model"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  const nlohmann::json cases = test::read_json(test::fixture("mead/bad.json"));
  REQUIRE(cases.size() == 5);
  for (const auto& c : cases) {
    const std::string name = c["case"].get<std::string>();
    if (name == "name") continue;
    INFO(name);
    const fs::path bad = test::fixture("mead/bad_" + name);
    // a prediction for the one sequence, so that the NaN is found when its ground truth is converted
    const fs::path pred = dir / ("pred_" + name);
    fs::create_directories(pred);
    const std::string stem = fs::path(c["file"].get<std::string>()).stem().string();
    std::vector<float> zeros(4 * 5023 * 3, 0.0f);
    io::write_npy((pred / (stem + ".npy")).string(), zeros.data(), {4, 5023, 3});
    auto e = test::lipbench("eval --data " + bad.string() + " --pred " + pred.string() + " --flame-model " + data +
                            "/generic_model.npz --no-sanity-checks --regions " + data + "/regions.json");
    CHECK(e.exit_code == 2);
    CHECK_THAT(e.err, Contains(c["file"].get<std::string>()) && Contains(c["message"].get<std::string>()));
    CHECK(std::count(e.err.begin(), e.err.end(), '\n') == 1);
  }
}

TEST_CASE("inspect of a 3D MEAD folder: its sequences by emotion and intensity, without a FLAME model", "[cli][mead]") {
  const std::string data = test::synth_dataset("mead-mini");
  auto r = test::lipbench("inspect " + data + " --json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = nlohmann::json::parse(r.out);
  CHECK(j["layout"] == "3dmead");
  CHECK(j["sequences"] == 21);
  CHECK(j["fps"] == 25);
  CHECK(j["vertices"].is_null());
  CHECK(j["emotions"] == nlohmann::json{{"neutral", 3}, {"happy", 6}, {"sad", 6}, {"angry", 6}});
  CHECK(j["intensities"] == nlohmann::json{{"level_1", 9}, {"level_2", 6}, {"level_3", 6}});
  CHECK(j["splits"]["test"] == 20);
  CHECK(j["splits"]["rest"] == 1);
  CHECK(j["audio"]["sequences_with_audio"] == 21);
  CHECK(j["regions"]["lips"].get<int>() > 0);
}

TEST_CASE("synth mead-mini: the same seed gives the same files, another seed other parameters", "[cli][mead][synth]") {
  const std::string cached = test::synth_dataset("mead-mini");  // seed 1, written by another process
  test::ScratchDir dir("mead_synth");
  for (const auto& [name, seed] : {std::pair<const char*, const char*>{"a", "1"}, {"c", "3"}}) {
    auto r = test::lipbench("synth --preset mead-mini -q --seed " + std::string(seed) + " --out " + (dir / name));
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  }
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir / "a")) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir / "a").string();
    INFO(rel);
    CHECK(test::slurp(e.path().string()) == test::slurp(cached + "/" + rel));
    ++files;
  }
  CHECK(files == 21 + 21 + 2 + 3);  // param/, wav/, regions/lve.txt + fdd.txt, regions.json + synth.json + the model
  CHECK(test::slurp((dir / "a") + "/param/M003_028_1_0.npy") != test::slurp((dir / "c") + "/param/M003_028_1_0.npy"));
}

}  // namespace LIPBENCH_UNITY_ID
