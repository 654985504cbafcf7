// Predictions as FLAME parameters (--pred-params, #26), in-process. Each layout's file was written
// by numpy (tools/fixtures/flame_param_fixtures.py) beside a flame:BLOCKS .npy whose columns numpy
// concatenated from the layout's definition in its source (ProbTalk3D, DiffPoseTalk, BEAT2): both
// must give the same vertices, bit for bit. The FLAME layer itself is checked against FLAME_PyTorch
// and smplx in tests/preprocess/flame_test.cpp; tests/cli/param_predictions_test.cpp scores a whole
// parameter prediction against FLAME_PyTorch's vertices.
#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>
#include <thread>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/npy.hpp"
#include "pipeline/param_predictions.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {
std::string fx(const std::string& name) { return test::fixture("flame_params/" + name); }
std::string model_file() { return test::fixture("flame/generic_model.pkl"); }

std::vector<float> vertices_of(const std::string& spec, const std::string& file, int64_t* frames = nullptr) {
  const auto pp = pipeline::param_predictions(spec, model_file());
  return pp->vertices(file, frames);
}

std::string option_error(const std::string& spec) {
  try {
    (void)pipeline::parse_param_layout(spec);
  } catch (const OptionError& e) {
    CHECK(e.file() == "pred_params");
    return e.reason();
  }
  FAIL("no OptionError for " << spec);
  return "";
}
}  // namespace

TEST_CASE("parse_param_layout: the presets and flame:BLOCKS spelled out", "[pipeline][params]") {
  const auto mead = pipeline::parse_param_layout("3dmead");
  CHECK(mead.container == "npy");
  CHECK(mead.width == 403);
  REQUIRE(mead.blocks.size() == 3);
  CHECK(mead.blocks[2].name == "jaw");
  CHECK(mead.blocks[2].offset == 400);

  const auto l = pipeline::parse_param_layout("flame:skip2,jaw3,expression50,shape10,eyes,trans3");
  REQUIRE(l.blocks.size() == 6);
  CHECK(l.width == 2 + 3 + 50 + 10 + 6 + 3);
  CHECK(l.blocks[2].name == "exp");  // "expression" is exp
  CHECK(l.blocks[2].offset == 5);
  CHECK(l.blocks[4].width == 6);     // eyes: its width may be left out
  CHECK(l.blocks[5].offset == 71);

  CHECK(pipeline::parse_param_layout("diffposetalk").container == "npz");
  CHECK(pipeline::parse_param_layout("beat2").container == "npz");
}

TEST_CASE("parse_param_layout refuses what is not a layout, naming --pred-params", "[pipeline][params]") {
  CHECK_THAT(option_error("vocaset"), Contains("unknown layout 'vocaset'"));
  CHECK_THAT(option_error("flame:"), Contains("names no blocks"));
  CHECK_THAT(option_error("flame:shape300,lips20"), Contains("'lips20' in 'flame:shape300,lips20' is not a block"));
  CHECK_THAT(option_error("flame:jaw4"), Contains("jaw is 3 columns"));
  CHECK_THAT(option_error("flame:shape"), Contains("needs its width"));
  CHECK_THAT(option_error("flame:shape301"), Contains("FLAME has 300 shape directions"));
  CHECK_THAT(option_error("flame:exp50,jaw3,exp50"), Contains("block 'exp' is given twice"));
  CHECK_THAT(option_error("flame:exp5x"), Contains("is not a whole number"));
  CHECK(pipeline::parse_param_layout("flame:skip1,jaw3,skip2").width == 6);  // skip may repeat
}

TEST_CASE("each layout's file gives the vertices of its columns spelled out as flame:BLOCKS", "[pipeline][params][unsanitized]") {
  const std::vector<std::array<std::string, 3>> cases = {
      {"3dmead", "3dmead/s01_a.npy", "flame:shape300,exp100,jaw3"},
      {"diffposetalk", "diffposetalk/s01_a.npz", "flame:shape100,exp50,global3,jaw3"},
      {"beat2", "beat2/s01_a.npz", "flame:exp100,jaw3,eyes6"},
  };
  for (const auto& [layout, file, spec] : cases) {
    INFO(layout);
    int64_t frames = 0, frames_equiv = 0;
    const std::vector<float> v = vertices_of(layout, fx(file), &frames);
    const std::vector<float> e = vertices_of(spec, fx("equiv_" + layout + "/s01_a.npy"), &frames_equiv);
    CHECK(frames == 5);
    CHECK(frames_equiv == 5);
    REQUIRE(v.size() == static_cast<size_t>(5 * 5023 * 3));
    CHECK(v == e);
  }
  // The comparison can fail: DiffPoseTalk's pose read the other way round moves the vertices.
  CHECK(vertices_of("diffposetalk", fx("diffposetalk/s01_a.npz")) !=
        vertices_of("flame:shape100,exp50,jaw3,global3", fx("equiv_diffposetalk/s01_a.npy")));
}

TEST_CASE("bad parameter files are refused with one line naming the file", "[pipeline][params]") {
  const auto cases = test::read_json(fx("bad.json"));
  REQUIRE(cases.size() == 4);
  for (const auto& c : cases) {
    const std::string dir = fx("bad/" + c["dir"].get<std::string>());
    const std::string file = dir + "/s01_a" + (c["layout"] == "diffposetalk" ? ".npz" : ".npy");
    INFO(file);
    const auto pp = pipeline::param_predictions(c["layout"].get<std::string>(), model_file());
    try {
      (void)pp->vertices(file, nullptr);
      FAIL("not refused");
    } catch (const InputError& e) {
      CHECK(e.file() == file);
      CHECK_THAT(e.reason(), Contains(c["message"].get<std::string>()));
    }
  }
}

TEST_CASE("param_predictions: the model is needed, read once, and recorded with its SHA-256",
          "[pipeline][params][unsanitized]") {
  CHECK(pipeline::param_predictions("", "") == nullptr);
  try {
    (void)pipeline::param_predictions("3dmead", "");
    FAIL("no error");
  } catch (const OptionError& e) {
    CHECK(e.file() == "flame_model");
  }
  CHECK(pipeline::shared_flame_model(model_file()) == pipeline::shared_flame_model(model_file()));
  const auto pp = pipeline::param_predictions("3dmead", model_file());
  const nlohmann::json r = pp->record();
  // hashlib's digest of the file flame_fixtures.py writes (tests/fixtures/flame/reference.json)
  const auto ref = test::read_json(std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/flame/reference.json");
  CHECK(r["flame_model"]["sha256"] == ref["generic_model_sha256"]);
  CHECK(r["flame_model"]["vertices"] == 5023);
  CHECK(r["layout"] == "3dmead");
  CHECK(r["width"] == 403);
  CHECK_THAT(r["source"].get<std::string>(), Contains("ProbTalk3D @ c7d157a"));
}

namespace {
std::string bs(const std::string& name) { return test::fixture("blendshapes/" + name); }

double max_abs_diff(const std::vector<float>& a, const io::NdArray& b) {
  const std::vector<float> e = b.to_float();
  REQUIRE(a.size() == e.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - e[i]));
  return m;
}
}  // namespace

TEST_CASE("blendshape weights become neutral + sum of weight * delta, through an .npz or a folder of ARKit-named meshes",
          "[pipeline][params][blendshapes]") {
  // numpy's float64 vertices of the same weights (tools/fixtures/blendshape_fixtures.py, UniTalker's formula)
  const io::NdArray expected = io::read_npy(bs("gt/s01_a.npy"));
  int64_t frames = 0;
  const auto npz = pipeline::param_predictions("blendshapes:emotalk", "", bs("basis.npz"));
  REQUIRE(npz->vertex_count() == 40);
  const std::vector<float> a = npz->vertices(bs("pred/s01_a.npy"), &frames);
  CHECK(frames == 6);
  CHECK(max_abs_diff(a, expected) < 1e-7);
  // the mesh folder holds neutral + delta written in 9 digits: the same vertices to float32 rounding
  const auto meshes = pipeline::param_predictions("blendshapes:emotalk", "", bs("basis_meshes"));
  CHECK(max_abs_diff(meshes->vertices(bs("pred/s01_a.npy"), nullptr), expected) < 1e-6);
  // the weights' columns in another order, named by a file: the same sum over the basis's rows
  const auto shuffled = pipeline::param_predictions("blendshapes:@" + bs("channels_shuffled.txt"), "", bs("basis.npz"));
  CHECK(shuffled->vertices(bs("pred_shuffled/s01_a.npy"), nullptr) == a);
  // ... and read in the wrong order, they would not be
  CHECK(npz->vertices(bs("pred_shuffled/s01_a.npy"), nullptr) != a);
  const nlohmann::json r = npz->record();
  CHECK(r["basis"]["sha256"] == test::read_json(bs("sha256.json"))["basis.npz"]);
  CHECK(r["basis"]["kind"] == "npz");
  CHECK(r["channels"].size() == 52);
  CHECK(r["channels"][24] == "jawOpen");
}

TEST_CASE("blendshape bases and weights that do not fit are refused, naming the file", "[pipeline][params][blendshapes]") {
  for (const auto& c : test::read_json(bs("bad.json"))) {
    const std::string basis = bs(c["basis"].get<std::string>());
    INFO(basis);
    try {
      (void)pipeline::param_predictions("blendshapes:emotalk", "", basis);
      FAIL("not refused");
    } catch (const Error& e) {
      CHECK_THAT(e.file(), Contains(basis));
      CHECK_THAT(e.reason(), Contains(c["message"].get<std::string>()));
    }
  }
  const auto pp = pipeline::param_predictions("blendshapes:emotalk", "", bs("basis.npz"));
  CHECK_THROWS_WITH(pp->vertices(bs("bad/width/s01_a.npy"), nullptr), Contains("has 51 weights per frame"));
  try {
    (void)pipeline::param_predictions("blendshapes:emotalk", "", "");
    FAIL("no error");
  } catch (const OptionError& e) {
    CHECK(e.file() == "basis");
  }
  CHECK_THAT(option_error("blendshapes"), Contains("needs its channel order"));
  try {
    (void)pipeline::parse_param_layout("blendshapes:jawOpen,jawOpen");
    FAIL("no error");
  } catch (const OptionError& e) {
    CHECK_THAT(e.reason(), Contains("channel 'jawOpen' is named twice"));
  }
  // an .npz whose rows the order does not count
  CHECK_THROWS_WITH(pipeline::param_predictions("blendshapes:emotalk", "", bs("basis.npz"), "jawOpen,mouthClose"),
                    Contains("has 52 blendshapes, but the channel order of its rows names 2"));
}

TEST_CASE("a plan computes the next files' identities together and changes no value, whichever thread asks first",
          "[pipeline][params][unsanitized]") {
  // eval's look-ahead (ParamPredictions::plan): 14 files, the identities of up to 8 computed in one
  // pass by whichever of two threads asks first. Every file must give the bits it gives without a
  // plan; the two numpy-written bad files in the window (a NaN, a wrong width) must be refused as
  // they are without one, and must not disturb the files around them.
  test::ScratchDir dir("plan");
  const io::NdArray a = io::read_npy(fx("3dmead/s01_a.npy"));
  REQUIRE(a.shape.size() == 3);
  const int64_t T = a.shape[1], W = a.shape[2];
  REQUIRE(W == 403);
  const std::vector<float> base = a.to_float();
  std::vector<std::string> files;
  for (int k = 0; k < 14; ++k) {
    const std::string f = dir / ("s01_" + std::to_string(100 + k) + ".npy");
    if (k == 4 || k == 9) {  // numpy's own bad files
      std::filesystem::copy_file(fx(k == 4 ? "bad/nan/s01_a.npy" : "bad/width/s01_a.npy"), f);
    } else {
      std::vector<float> v = base;
      for (int64_t t = 0; t < T; ++t) {
        // shapes: k % 5 distinct identities (files 2 and 7 share one; so do 3, 8 and 13), the
        // expression scaled per file, the jaw shifted
        for (int64_t c = 0; c < 300; ++c) v[static_cast<size_t>(t * W + c)] = base[static_cast<size_t>(c)] * (1.0f + 0.1f * static_cast<float>(k % 5));
        for (int64_t c = 300; c < 400; ++c) v[static_cast<size_t>(t * W + c)] *= 0.5f + 0.1f * static_cast<float>(k);
        v[static_cast<size_t>(t * W + 400)] += 0.01f * static_cast<float>(k);
      }
      io::write_npy(f, v.data(), {1, T, W});
    }
    files.push_back(f);
  }
  struct Outcome {
    std::vector<float> v;
    std::string error;
  };
  auto convert = [](const pipeline::ParamPredictions& pp, const std::string& f) {
    Outcome o;
    try {
      o.v = pp.vertices(f, nullptr);
    } catch (const InputError& e) {
      o.error = e.what();
    }
    return o;
  };
  const auto plain = pipeline::param_predictions("3dmead", model_file());
  std::vector<Outcome> want;
  for (const auto& f : files) want.push_back(convert(*plain, f));
  CHECK_THAT(want[4].error, Contains("is NaN"));
  CHECK_THAT(want[9].error, Contains("402 parameters per frame"));
  for (int round = 0; round < 2; ++round) {
    const auto planned = pipeline::param_predictions("3dmead", model_file());
    planned->plan(files);
    std::vector<Outcome> got(files.size());
    // round 0: two threads taking files in turn (as eval's engine does); round 1: backwards, so
    // that every look-ahead window starts at a file another batch may already hold
    auto worker = [&](size_t first) {
      for (size_t i = first; i < files.size(); i += 2) {
        const size_t k = round == 0 ? i : files.size() - 1 - i;
        got[k] = convert(*planned, files[k]);
      }
    };
    std::thread t1(worker, 0), t2(worker, 1);
    t1.join();
    t2.join();
    for (size_t k = 0; k < files.size(); ++k) {
      INFO("round " << round << ", file " << k);
      CHECK(got[k].error == want[k].error);
      CHECK((got[k].v.size() == want[k].v.size() &&
             std::memcmp(got[k].v.data(), want[k].v.data(), want[k].v.size() * sizeof(float)) == 0));
    }
  }
}

}  // namespace LIPBENCH_UNITY_ID
