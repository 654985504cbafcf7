#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

TEST_CASE("inspect reads a Python-2-style FLAME_masks-like pickle", "[cli][inspect]") {
  auto r = test::lipbench("inspect " + test::fixture("regions/masks_p0.pkl") + " --json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["type"] == "pickle");
  CHECK(j["content"]["type"] == "dict");
  CHECK(j["content"]["items"]["lips"]["type"] == "ndarray");
  CHECK(j["content"]["items"]["lips"]["dtype"] == "<i8");
  CHECK(j["content"]["items"]["lips"]["shape"] == nlohmann::json::array({6}));
  CHECK(j["content"]["items"]["lips"]["max"] == 12.0);
}

TEST_CASE("inspect reads the crafted Python-2 protocol-0 FLAME_masks pickle (cPickle opcodes)", "[cli][inspect]") {
  auto r = test::lipbench("inspect --json " + test::fixture("pickle/py2_flame_masks_p0.pkl"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  const auto& lips = j["content"]["items"]["lips"];
  CHECK(lips["type"] == "ndarray");
  CHECK(lips["dtype"] == "<i8");
  CHECK(lips["shape"] == nlohmann::json::array({254}));  // FLAME's 254 entries (250 unique)
}

TEST_CASE("inspect summarises npy arrays, meshes, stores and audio", "[cli][inspect]") {
  auto npy = test::lipbench("inspect --json " + test::fixture("dataset/faceformer/vertices_npy/FaceTalk_170728_03272_TA_sentence22.npy"));
  REQUIRE(npy.exit_code == 0);
  auto j = nlohmann::json::parse(npy.out);
  CHECK(j["array"]["shape"] == nlohmann::json::array({31, 60}));
  CHECK(j["array"]["dtype"] == "<f4");
  auto mesh = test::lipbench("inspect --json " + test::fixture("dataset/external/actor_a/template.obj"));
  REQUIRE(mesh.exit_code == 0);
  CHECK(nlohmann::json::parse(mesh.out)["vertices"] == 20);
  auto wav = test::lipbench("inspect --json " + test::fixture("dataset/faceformer/wav/FaceTalk_170728_03272_TA_sentence22.wav"));
  REQUIRE(wav.exit_code == 0);
  CHECK(nlohmann::json::parse(wav.out)["sample_rate"] == 22000);
  auto text = test::lipbench("inspect " + test::fixture("regions/masks_p2.pkl"));
  CHECK(text.exit_code == 0);
  CHECK_THAT(text.out, Contains("lips"));
}

TEST_CASE("inspect of a bad file exits 2 naming it", "[cli][inspect]") {
  auto r = test::lipbench("inspect " + test::fixture("eval/hostile.pkl"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("hostile.pkl") && Contains("os.system"));
  auto r2 = test::lipbench("inspect /nonexistent/file.npy");
  CHECK(r2.exit_code == 2);
  CHECK_THAT(r2.err, Contains("/nonexistent/file.npy"));
}

// ---- folders, JSON files and long containers (#14): expected facts come from the fixture writers
// (tools/fixtures/dataset_fixtures.py, eval_fixtures.py) through the filesystem and numpy.
namespace {
namespace fs = std::filesystem;

std::vector<std::string> npy_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".npy") out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

/// numpy's view of an npy file's shape, e.g. "31,60".
std::string numpy_shape(const std::string& path) {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np; print(','.join(map(str, np.load('" + path +
                     "', mmap_mode='r').shape)))\"");
  REQUIRE(r.exit_code == 0);
  return r.out.substr(0, r.out.find('\n'));
}

/// `lipbench inspect --json ARGS`, required to succeed, parsed.
nlohmann::json inspect_json(const std::string& args) {
  auto r = test::lipbench("inspect --json " + args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return nlohmann::json::parse(r.out);
}

/// Total frames of the dataset fixture's sequences, as the writer recorded them (numpy's T).
int64_t expected_frames(const nlohmann::json& exp) {
  int64_t frames = 0;
  for (const auto& [id, s] : exp["sequences"].items()) frames += s["T"].get<int64_t>();
  return frames;
}
}  // namespace

TEST_CASE("inspect on a FaceFormer folder says layout, subjects, sequences, fps, V, regions", "[cli][inspect]") {
  const std::string dir = test::fixture("dataset/faceformer");
  test::require_fixture(dir + "/vertices_npy");
  auto j = inspect_json(dir);
  CHECK(j["kind"] == "dataset");
  CHECK(j["layout"] == "faceformer");
  const auto files = npy_files(dir + "/vertices_npy");
  REQUIRE(files.size() == 4);
  CHECK(j["sequences"] == files.size());
  std::set<std::string> subjects;  // <subject>_<sentence>.npy, subjects contain '_'
  for (const auto& f : files) subjects.insert(f.substr(0, f.rfind('_')));
  CHECK(j["subjects"] == nlohmann::json(std::vector<std::string>(subjects.begin(), subjects.end())));
  CHECK(j["templates"].size() == subjects.size());
  CHECK(j["fps"] == 60.0);  // FaceFormer's layout stores VOCASET's 60 fps
  auto exp = test::read_json(test::fixture("dataset/expected.json"));
  CHECK(j["vertices"] == exp["V"]);
  const int64_t frames = expected_frames(exp);
  CHECK(j["frames"] == frames);
  // regions.json as the fixture wrote it: sizes are the unique indices, the lip pair as written.
  auto reg = test::read_json(dir + "/regions.json");
  REQUIRE(j["regions"].size() == reg["regions"].size());
  for (const auto& [name, idx] : reg["regions"].items()) {
    INFO(name);
    std::set<int> unique(idx.begin(), idx.end());
    CHECK(j["regions"][name] == unique.size());
  }
  CHECK_THAT(j["regions_source"].get<std::string>(), Contains("regions.json"));
  CHECK(j["lip_pair"]["upper"] == reg["lip_pair"]["upper"]);
  CHECK(j["lip_pair"]["lower"] == reg["lip_pair"]["lower"]);
  CHECK(j["audio"]["present"] == true);
  CHECK(j["audio"]["sequences_with_audio"] == npy_files(dir + "/vertices_npy").size());  // one wav each
  CHECK(j["splits"].contains("train"));  // VOCASET subjects → the standard split

  auto text = test::lipbench("inspect " + dir);
  REQUIRE(text.exit_code == 0);
  CHECK_THAT(text.out, Contains("layout: \"faceformer\"") && Contains("fps: 60") && Contains("lips: 4"));
}

TEST_CASE("inspect on a raw VOCASET folder", "[cli][inspect]") {
  const std::string dir = test::fixture("dataset/raw");
  test::require_fixture(dir + "/data_verts.npy");
  auto j = inspect_json(dir);
  auto exp = test::read_json(test::fixture("dataset/expected.json"));
  CHECK(j["layout"] == "vocaset_raw");
  CHECK(j["sequences"] == exp["sequences"].size());
  CHECK(j["fps"] == 60.0);
  CHECK(j["vertices"] == exp["V"]);
  const int64_t frames = expected_frames(exp);
  CHECK(j["frames"] == frames);
  // data_verts.npy holds every frame of every sequence, one row each
  CHECK(numpy_shape(dir + "/data_verts.npy") == std::to_string(frames) + "," + exp["V"].dump() + ",3");
  CHECK(j["audio"]["present"] == fs::exists(dir + "/raw_audio_fixed.pkl"));
  CHECK(j["regions"].contains("lips"));
}

TEST_CASE("inspect on external sequences reports no frame rate instead of inventing one", "[cli][inspect]") {
  const std::string dir = test::fixture("dataset/external/actor_a");
  test::require_fixture(dir + "/template.obj");
  auto j = inspect_json(dir);
  CHECK(j["layout"] == "external");
  CHECK(j["fps"].is_null());
  CHECK(j["sequences"] == 2);  // take1/ (12 .obj frames) and take2.npy
  CHECK(j["frames"] == 12 + 9);
}

TEST_CASE("inspect on a prediction folder: ids, conditions, shapes from the headers", "[cli][inspect]") {
  const std::string pred = test::fixture("eval/pred");
  test::require_fixture(pred);
  auto j = inspect_json(pred);
  const auto files = npy_files(pred);
  REQUIRE(!files.empty());
  CHECK(j["kind"] == "predictions");
  CHECK(j["sequences"] == files.size());
  CHECK(j["files"] == files.size());
  CHECK(j["conditions"].empty());
  REQUIRE(j["samples"].size() == std::min<size_t>(3, files.size()));
  for (const auto& s : j["samples"]) {
    const std::string shape = numpy_shape(pred + "/" + s["file"].get<std::string>());
    INFO(s.dump() << " numpy: " << shape);
    // numpy's shape: (T, V·3) or (T, V, 3) — the fixture writes both
    std::vector<int64_t> dims;
    for (size_t a = 0, b; a <= shape.size(); a = b + 1) {
      b = std::min(shape.find(',', a), shape.size());
      dims.push_back(std::stoll(shape.substr(a, b - a)));
    }
    CHECK(s["shape"] == nlohmann::json(dims));
    CHECK(s["frames"] == dims[0]);
    CHECK(s["vertices"] == (dims.size() == 2 ? dims[1] / 3 : dims[1]));
  }

  const std::string cond = test::fixture("eval/conditions");
  auto cj = inspect_json(cond);
  std::set<std::string> conditions, ids;
  for (const auto& f : npy_files(cond)) {
    const auto at = f.find("_condition_");
    REQUIRE(at != std::string::npos);
    ids.insert(f.substr(0, at));
    conditions.insert(f.substr(at + 11, f.size() - at - 11 - 4));
  }
  CHECK(cj["sequences"] == ids.size());
  CHECK(cj["conditions"] == nlohmann::json(std::vector<std::string>(conditions.begin(), conditions.end())));
}

TEST_CASE("inspect on a folder that is neither dataset nor predictions exits 2 with one line", "[cli][inspect]") {
  const std::string dir = test::fixture("dataset/not_a_dataset");
  test::require_fixture(dir);
  auto r = test::lipbench("inspect " + dir);
  CHECK(r.exit_code == 2);
  CHECK(r.out.empty());
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_THAT(r.err, Contains("lipbench: " + dir + ": not a dataset folder") && Contains("notes.txt"));
}

TEST_CASE("inspect summarises a lipbench result JSON and shows a plain JSON's keys", "[cli][inspect]") {
  test::ScratchDir dir("inspect-json");
  auto ev = test::lipbench("eval --data " + test::fixture("dataset/faceformer") + " --pred " + test::fixture("eval/pred") +
                           " --quiet --json " + (dir / "r.json"));
  INFO(ev.err);
  REQUIRE(ev.exit_code == 0);
  auto j = inspect_json(dir / "r.json");
  auto exp = test::read_json(test::fixture("eval/expected.json"));  // numpy's values
  CHECK(j["type"] == "lipbench-result");
  CHECK(j["method"] == "pred");
  CHECK(j["layout"] == "faceformer");
  CHECK(j["split"].is_null());
  CHECK(j["sequences"] == npy_files(test::fixture("eval/pred")).size());
  CHECK(j["warnings"] == 0);
  REQUIRE(j["metrics"].contains("l2_lip"));
  CHECK(j["metrics"]["l2_lip"]["unit"] == "mm");
  CHECK(j["metrics"]["l2_lip"]["value"].get<double>() == Approx(exp["summary"]["l2_lip"].get<double>()).epsilon(1e-6));
  auto text = test::lipbench("inspect " + (dir / "r.json"));
  REQUIRE(text.exit_code == 0);
  CHECK_THAT(text.out, Contains("l2_lip: ") && Contains(" mm\n") && Contains("sequences: 4"));

  std::ofstream(dir / "plain.json") << R"({"name": "x", "list": [1, 2, 3], "nested": {"a": 1, "b": 2}, "n": 7})";
  auto p = test::lipbench("inspect --json " + (dir / "plain.json"));
  REQUIRE(p.exit_code == 0);
  auto pj = nlohmann::json::parse(p.out);
  CHECK(pj["type"] == "json");
  CHECK(pj["len"] == 4);
  CHECK(pj["keys"]["list"]["type"] == "array");
  CHECK(pj["keys"]["list"]["size"] == 3);
  CHECK(pj["keys"]["nested"]["size"] == 2);
  CHECK(pj["keys"]["n"]["value"] == 7);
  auto pt = test::lipbench("inspect " + (dir / "plain.json"));
  CHECK_THAT(pt.out, Contains("list: array (3)") && Contains("name: string \"x\""));

  std::ofstream(dir / "broken.json") << "{\"a\": ";
  auto b = test::lipbench("inspect " + (dir / "broken.json"));
  CHECK(b.exit_code == 2);
  CHECK_THAT(b.err, Contains("broken.json"));
}

TEST_CASE("inspect cuts long pickles to 10 entries per level unless --full", "[cli][inspect]") {
  test::ScratchDir dir("inspect-pkl");
  const std::string p = dir / "long.pkl", nested = dir / "nested.pkl";
  REQUIRE(test::run(std::string(LIPBENCH_PYTHON) + " -c \"import pickle; pickle.dump({i: i for i in range(1000)}, open('" + p +
                    "','wb'), protocol=2)\"").exit_code == 0);
  // subj_seq_to_idx-like: the limit must hold inside the inner dicts and lists too
  REQUIRE(test::run(std::string(LIPBENCH_PYTHON) + " -c \"import pickle; pickle.dump({'s%d' % i: {j: list(range(25)) for j in range(100)} "
                    "for i in range(50)}, open('" + nested + "','wb'), protocol=2)\"").exit_code == 0);
  auto s = test::lipbench("inspect " + p);
  INFO(s.err);
  REQUIRE(s.exit_code == 0);
  CHECK_THAT(s.out, Contains("dict (1000 entries)") && Contains("  9: int 9\n") && Contains("… 990 more"));
  CHECK_THAT(s.out, !Contains("998: int 998"));
  auto f = test::lipbench("inspect --full " + p);
  REQUIRE(f.exit_code == 0);
  CHECK_THAT(f.out, Contains("998: int 998") && !Contains("more"));

  auto sj = nlohmann::json::parse(test::lipbench("inspect --json " + p).out);
  CHECK(sj["content"]["len"] == 1000);
  CHECK(sj["content"]["items"].size() == 10);
  CHECK(sj["content"]["more"] == 990);
  auto fj = nlohmann::json::parse(test::lipbench("inspect --json --full " + p).out);
  CHECK(fj["content"]["items"].size() == 1000);
  CHECK(!fj["content"].contains("more"));

  auto nj = nlohmann::json::parse(test::lipbench("inspect --json " + nested).out);
  const auto& outer = nj["content"];
  CHECK(outer["items"].size() == 10);
  CHECK(outer["more"] == 40);
  const auto& inner = outer["items"]["s0"];
  CHECK(inner["len"] == 100);
  CHECK(inner["items"].size() == 10);
  CHECK(inner["more"] == 90);
  const auto& list = inner["items"]["0"];
  CHECK(list["len"] == 25);
  CHECK(list["items"].size() == 10);
  CHECK(list["more"] == 15);
  auto nt = test::lipbench("inspect " + nested).out;
  CHECK(std::count(nt.begin(), nt.end(), '\n') < 1500);  // 10 × 10 × 10 entries and their headers
  auto nf = nlohmann::json::parse(test::lipbench("inspect --json --full " + nested).out);
  CHECK(nf["content"]["items"]["s49"]["items"]["99"]["items"].size() == 25);
}

// ---- PyTorch checkpoints (issue #23): files written by torch.save (tools/fixtures/torch_fixtures.py),
// expected names, dtypes and shapes as torch recorded them.
namespace {
std::string torch_fixture(const std::string& name) {
  const std::string p = test::fixture("torch/" + name);
  test::require_fixture(p);
  return p;
}
}  // namespace

TEST_CASE("inspect lists a Lightning checkpoint's tensors and plain entries", "[cli][inspect][torch]") {
  const std::string ckpt = torch_fixture("lightning.ckpt");
  const nlohmann::json e = test::read_json(torch_fixture("lightning.expected.json"));
  const nlohmann::json j = inspect_json(ckpt);
  CHECK(j["type"] == "pytorch");
  CHECK(j["state_dict"] == "state_dict");
  REQUIRE(!e["tensors"].empty());
  REQUIRE(j["tensors"].size() == e["tensors"].size());
  int64_t elements = 0;
  for (const auto& [name, t] : e["tensors"].items()) {
    INFO(name);
    REQUIRE(j["tensors"].contains(name));
    CHECK(j["tensors"][name]["dtype"] == t["dtype"]);
    CHECK(j["tensors"][name]["shape"] == t["shape"]);
    int64_t n = 1;
    for (int64_t d : t["shape"]) n *= d;
    CHECK(j["tensors"][name]["elements"] == n);
    elements += n;
  }
  CHECK(j["tensor_count"] == e["tensors"].size());
  CHECK(j["parameters"] == elements);
  for (const auto& [k, v] : e["entries"].items()) {
    INFO(k);
    CHECK(j["entries"][k]["value"] == v);
  }
  const auto& hp = j["entries"]["hyper_parameters"]["items"];
  CHECK(hp["args"]["type"] == "object");
  CHECK(hp["args"]["class"] == "argparse.Namespace");
  CHECK(hp["args"]["state"]["items"]["dataset"]["value"] == "vocaset");
  CHECK(hp["extra"]["class"] == "pytorch_lightning.utilities.parsing.AttributeDict");
  CHECK(hp["extra"]["items"]["items"]["window"]["value"] == 3);
  CHECK(j["entries"]["optimizer_states"]["type"] == "list");
  // model.lin.* is no family's state_dict: the recognition says so, naming the nearest family
  REQUIRE(j.contains("architecture"));
  CHECK_THAT(j["architecture"].get<std::string>(), Catch::StartsWith("none (not a checkpoint of a known architecture"));
  CHECK_THAT(j["architecture"].get<std::string>(), Catch::Contains("nearest:"));
}

TEST_CASE("inspect names the family and set-up of a FaceFormer and a CodeTalker checkpoint", "[cli][inspect][torch]") {
  const std::string src = LIPBENCH_SOURCE_DIR "/tests/fixtures/";
  auto r = test::lipbench("inspect " + src + "faceformer/biwi.pth");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("architecture: faceformer (biwi)"));
  r = test::lipbench("inspect " + src + "codetalker/vocaset_stage2.pth.tar");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("architecture: codetalker (vocaset)"));
  r = test::lipbench("inspect " + src + "codetalker/vocaset_stage1.pth.tar");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("CodeTalker stage-1 VQ-VAE") && Catch::Contains("--vqvae"));
}

TEST_CASE("inspect X.pth prints one line per tensor: name, dtype, shape", "[cli][inspect][torch]") {
  const std::string pth = torch_fixture("sd.pth");
  const nlohmann::json e = test::read_json(torch_fixture("sd.expected.json"));
  auto r = test::lipbench("inspect " + pth);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("type: pytorch"));
  CHECK_THAT(r.out, Contains("state_dict: the root"));
  CHECK_THAT(r.out, Contains("tensors: " + std::to_string(e["tensors"].size()) + ","));
  REQUIRE(e["tensors"].size() >= 19);
  std::istringstream lines(r.out);
  std::string line;
  size_t found = 0;
  while (std::getline(lines, line)) {
    std::istringstream w(line);
    std::string name, dtype, shape;
    w >> name >> dtype >> shape;
    if (!e["tensors"].contains(name)) continue;
    INFO(line);
    CHECK(dtype == e["tensors"][name]["dtype"].get<std::string>());
    CHECK(shape == e["tensors"][name]["shape"].dump());
    ++found;
  }
  CHECK(found == e["tensors"].size());
  // .pth.tar: the extension is .tar, recognised all the same
  auto tar = test::lipbench("inspect " + (torch_fixture("ckpt.pth.tar")));
  CHECK(tar.exit_code == 0);
  CHECK_THAT(tar.out, Contains("state_dict: 'state_dict'") && Contains("epoch: int 3"));
}

TEST_CASE("inspect of a refused PyTorch file exits 2 with one line naming it", "[cli][inspect][torch]") {
  const std::pair<const char*, const char*> cases[] = {
      {"module.pth", "class 'models.faceformer.Faceformer' (a whole pickled module, not a state_dict)"},
      {"evil.pth", "pickle calls 'posix.system'"},
      {"legacy.pth", "legacy PyTorch format"},
      {"truncated.pth", "truncated"},
      {"garbage.pth", "not a PyTorch checkpoint"},
  };
  for (const auto& [file, want] : cases) {
    INFO(file);
    const std::string path = torch_fixture(file);
    auto r = test::lipbench("inspect " + path);
    CHECK(r.exit_code == 2);
    CHECK(r.out.empty());
    CHECK_THAT(r.err, Contains(path) && Contains(want));
    CHECK(test::count_lines(r.err) == 1);
  }
}

TEST_CASE("inspect recognises a FLAME model pickle: chumpy arrays and a scipy csc J_regressor, read without running them",
          "[cli][inspect][flame]") {
  // tools/fixtures/flame_fixtures.py: FLAME 2020's layout (chumpy.ch.Ch v_template and shapedirs,
  // scipy.sparse.csc.csc_matrix J_regressor with 12 entries per joint, kintree_table[0][0] = 2**32 - 1).
  auto r = test::lipbench("inspect --json " + test::fixture("flame/generic_model.pkl"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["type"] == "pickle");
  const auto& items = j["content"]["items"];
  CHECK(items["v_template"]["type"] == "ndarray");  // the Ch reads as its array
  CHECK(items["v_template"]["shape"] == nlohmann::json::array({5023, 3}));
  CHECK(items["shapedirs"]["shape"] == nlohmann::json::array({5023, 3, 400}));
  CHECK(items["J_regressor"]["class"] == "scipy.sparse.csc.csc_matrix");
  const auto& f = j["flame_model"];
  CHECK(f["vertices"] == 5023);
  CHECK(f["faces"] == 9976);
  CHECK(f["shape_directions"] == 300);
  CHECK(f["expression_directions"] == 100);
  CHECK(f["pose_directions"] == 36);
  CHECK(f["joints"] == 5);
  CHECK(f["parents"] == nlohmann::json::array({-1, 0, 1, 1, 1}));
  CHECK(f["j_regressor"]["storage"] == "csc");
  CHECK(f["j_regressor"]["nonzeros"] == 60);
  // Not a FLAME file: no flame_model block.
  auto m = test::lipbench("inspect --json " + test::fixture("regions/masks_p0.pkl"));
  CHECK_FALSE(nlohmann::json::parse(m.out).contains("flame_model"));
}

}  // namespace LIPBENCH_UNITY_ID
