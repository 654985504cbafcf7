// pipeline::adapt_model in-process against the PyTorch references of tools/fixtures/adapt_fixtures.py
// (tools/reference_adapt.py, tools/reference_imitator.py): features given, a dataset with the
// Imitator runner, the official protocol's replay, --cache-dropout, and the refusals, each an
// error naming the option. The model file and its log are written with write_adapted_model.
// tests/runner/adapt_test.cpp keeps what `lipbench adapt` adds (exit 2 with one line and nothing
// written, Ctrl-C, the model file of one end-to-end run).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/safetensors.hpp"
#include "pipeline/adapt.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {

std::vector<float> tensor(const io::SafeTensors& st, const std::string& name) { return st.at(name).to_float(); }

std::vector<double> to_d(const std::vector<float>& v) { return {v.begin(), v.end()}; }

// max |a − b| / max |b|
double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double d = 0, s = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  for (double x : b) s = std::max(s, std::abs(x));
  return s > 0 ? d / s : d;
}

/// What `lipbench adapt --model <dir>/model.safetensors --out <out> --quiet` fills in (the flags'
/// defaults), with two threads and no progress bars.
pipeline::AdaptRequest adapt_request(const std::string& dir, const std::string& out) {
  pipeline::AdaptRequest r;
  r.model = dir + "/model.safetensors";
  r.out = out;
  r.threads = 2;
  r.progress = false;
  r.command_line = "lipbench adapt (in-process test)";
  return r;
}

/// The dataset of adapt/<dir> (a FaceFormer-layout folder) and its subject.
pipeline::AdaptRequest dataset_request(const std::string& dir, const std::string& out) {
  auto r = adapt_request(dir, out);
  r.data = dir + "/data";
  r.subject = "FaceTalk_170731_00024_TA";
  return r;
}

/// Adapts and writes the model and its log to r.out; returns the outcome.
pipeline::AdaptOutcome adapt_and_write(const pipeline::AdaptRequest& r) {
  pipeline::AdaptOutcome o = pipeline::adapt_model(r);
  pipeline::write_adapted_model(o, r.out);
  return o;
}

std::string adapt_error(const pipeline::AdaptRequest& r) {
  return test::error_of([&] { pipeline::adapt_model(r); });
}

// The adapted model file `out` against the replay's style / final_weight / final_bias (max
// relative difference below `tol`); the style is obj_vector's column `condition`.
void check_adapted_model(const std::string& out, const std::map<std::string, io::NdArray>& want, int64_t condition,
                         double tol) {
  const io::SafeTensors st = io::SafeTensors::open(out);
  const auto obj = tensor(st, "obj_vector.weight");
  const int64_t fd = st.at("obj_vector.weight").shape[0], nc = st.at("obj_vector.weight").shape[1];
  std::vector<double> style;
  for (int64_t i = 0; i < fd; ++i) style.push_back(obj[size_t(i * nc + condition)]);
  CHECK(rel_diff(style, want.at("style").to_double()) < tol);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.weight")), want.at("final_weight").to_double()) < tol);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.bias")), want.at("final_bias").to_double()) < tol);
}

}  // namespace

TEST_CASE("adapt_model with given features writes the PyTorch-agreeing model and the log", "[pipeline][adapt]") {
  test::ScratchDir tmp("adapt-inproc");
  const std::string dir = test::fixture("adapt/basic");
  auto r = adapt_request(dir, tmp / "adapted.safetensors");
  r.features_npz = dir + "/features.npz";
  r.protocol = "lipbench";
  r.stages = "style,basis";
  r.epochs = "20,20";
  r.lr = 1e-4;
  const auto o = adapt_and_write(r);
  const auto want = io::read_npz(dir + "/expected.npz");
  const io::SafeTensors in = io::SafeTensors::open(dir + "/model.safetensors");
  const io::SafeTensors st = io::SafeTensors::open(r.out);
  CHECK(st.tensors().size() == in.tensors().size());
  CHECK(tensor(st, "audio_feature_map.weight") == tensor(in, "audio_feature_map.weight"));
  CHECK(tensor(st, "vertice_map_r.decoder.2.weight") == tensor(in, "vertice_map_r.decoder.2.weight"));
  // obj_vector is feature_dim × 8 conditions: column 2 (the default condition) is the new style.
  const auto obj = tensor(st, "obj_vector.weight"), obj0 = tensor(in, "obj_vector.weight");
  REQUIRE(st.at("obj_vector.weight").shape == std::vector<int64_t>({int64_t(obj.size() / 8), 8}));
  const auto want_style = want.at("style").to_double();
  const size_t fd = obj.size() / 8;
  REQUIRE(want_style.size() == fd);
  std::vector<double> style;
  for (size_t i = 0; i < fd; ++i) {
    style.push_back(obj[i * 8 + 2]);
    for (size_t k = 0; k < 8; ++k)
      if (k != 2) CHECK(obj[i * 8 + k] == obj0[i * 8 + k]);
  }
  CHECK(rel_diff(style, want_style) < 1e-4);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.weight")), want.at("final_weight").to_double()) < 1e-4);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.bias")), want.at("final_bias").to_double()) < 1e-4);
  CHECK(st.metadata().at("format") == "lipbench-imitator-v1");
  CHECK(st.metadata().at("note") == "adapt fixture");
  CHECK(st.metadata().at("adapted_from") == dir + "/model.safetensors");
  const nlohmann::json log = test::read_json(r.out + ".log.json");
  CHECK(test::slurp(r.out + ".log.json") == o.log.dump(1) + "\n");  // the log written is the outcome's
  REQUIRE(log["stages"].size() == 2);
  CHECK(log["stages"][0]["name"] == "style");
  CHECK(log["stages"][1]["name"] == "basis");
  CHECK(rel_diff(log["stages"][1]["losses"].get<std::vector<double>>(), want.at("losses_basis").to_double()) < 1e-5);
  CHECK(log["references"].size() == 3);
  CHECK(o.references == 3);
  CHECK(log["settings"]["epochs"] == nlohmann::json({20, 20}));
  CHECK(log["settings"]["lambda_vel"] == 10.0);
  CHECK(log["settings"]["order"] == "given");
  CHECK(log["lipbench"]["command"] == "lipbench adapt (in-process test)");  // from the request
}

TEST_CASE("adapt_model: bad settings and inputs are errors naming the option or the file", "[pipeline][adapt][errors]") {
  test::ScratchDir tmp("adapt-inproc-bad");
  const std::string dir = test::fixture("adapt/basic");
  auto base = adapt_request(dir, tmp / "a.safetensors");
  base.protocol = "lipbench";
  base.features_npz = dir + "/features.npz";
  auto r = base;
  r.epochs = "1,2,3";
  CHECK(adapt_error(r) == "epochs: 3 epoch counts for 2 stages (style,basis): give one per stage");
  r = base;
  r.lr = 0;
  CHECK_THAT(adapt_error(r), Contains("lr: learning rate must be > 0"));
  r = base;
  r.stages = "style,shape";
  CHECK(adapt_error(r) == "stages: unknown stage 'shape' (valid: style, basis)");
  r = base;
  r.condition = 9;
  CHECK(adapt_error(r) == "condition: condition 9 is outside [0, 8)");
  r = base;
  r.protocol = "official";
  r.model = tmp / "missing.safetensors";
  CHECK_THAT(adapt_error(r), Contains(tmp / "missing.safetensors"));
  // A model without the motion decoder names the file and the tensor.
  r.model = dir + "/features.npz";
  CHECK_THAT(adapt_error(r), Contains(dir + "/features.npz"));
  r = adapt_request(dir, tmp / "a.safetensors");
  r.data = dir;
  r.subject = "S";
  CHECK(adapt_error(r) == "refs: give exactly one of refs N and ref_sentences a,b,..");
  CHECK(std::filesystem::is_empty(tmp.path));  // adapt_model writes nothing
}

TEST_CASE("adapt_model on a dataset with the Imitator runner equals PyTorch's adaptation", "[pipeline][adapt]") {
  // adapt/dataset: a tiny Imitator model (tools/reference_imitator.py) and a FaceFormer-layout
  // folder whose 60 fps ground truth is the model's own output for another condition; expected =
  // PyTorch's adaptation on the reference's viseme features.
  const std::string dir = test::fixture("adapt/dataset");
  test::require_fixture(dir + "/model.safetensors");
  test::ScratchDir tmp("adapt-inproc-data");
  auto r = dataset_request(dir, tmp / "a.safetensors");
  r.ref_sentences = "sentence01,sentence03";
  r.protocol = "lipbench";
  r.epochs = "5,5";
  r.lr = 1e-3;
  r.condition = 2;
  adapt_and_write(r);
  const auto want = io::read_npz(dir + "/expected.npz");
  // The runner's viseme features match PyTorch's to ~1e-5, hence a looser bound than the
  // features-given tests.
  check_adapted_model(r.out, want, 2, 1e-3);
  CHECK(io::SafeTensors::open(r.out).metadata().at("subject") == "FaceTalk_170731_00024_TA");
  const nlohmann::json log = test::read_json(r.out + ".log.json");
  CHECK(log["references"] == nlohmann::json({"FaceTalk_170731_00024_TA_sentence01", "FaceTalk_170731_00024_TA_sentence03"}));
  CHECK(rel_diff(log["stages"][0]["losses"].get<std::vector<double>>(), want.at("losses_style").to_double()) < 1e-3);

  // refs N draws from the subject's sequences with the seed (preprocess/references.hpp).
  auto drawn = dataset_request(dir, tmp / "b.safetensors");
  drawn.refs = 2;
  drawn.seed = 3;
  drawn.epochs = "1,1";
  drawn.protocol = "lipbench";
  const auto o2 = pipeline::adapt_model(drawn);
  CHECK(o2.log["references"].size() == 2);
  CHECK(o2.log["selection"]["seed"] == 3);
  // An unknown subject / sentence names the data folder.
  auto unknown = dataset_request(dir, tmp / "c.safetensors");
  unknown.ref_sentences = "sentence09";
  CHECK(adapt_error(unknown) == dir + "/data: no sequence 'FaceTalk_170731_00024_TA_sentence09'");
}

TEST_CASE("adapt_model under the official protocol equals the PyTorch replay of the official code", "[pipeline][adapt][official]") {
  // adapt/dataset_official (tools/fixtures/adapt_fixtures.py): a first_token "style" model, 60 fps
  // ground truth with T30 + 1 frames at 30 fps; the replay (tools/reference_adapt.py with
  // tools/reference_imitator.py's features) interpolates the features to the ground truth's
  // length, shuffles with the seed, validates every 2nd epoch, keeps the best-validation state
  // under the official callbacks (best from +inf, patience 2 from the first validation) and
  // computes each sequence's features at its first visit of a stage, with the style of then.
  const std::string dir = test::fixture("adapt/dataset_official");
  test::require_fixture(dir + "/expected.json");
  const nlohmann::json want = test::read_json(dir + "/expected.json");
  test::ScratchDir tmp("adapt-inproc-official");
  auto r = dataset_request(dir, tmp / "a.safetensors");
  r.protocol = "official";
  r.ref_sentences = "sentence01,sentence03,sentence04";
  r.val_sentences = "sentence02";
  r.epochs = "8,8";
  r.lr = 1e-3;
  r.seed = 5;
  r.patience = 2;
  r.condition = 2;
  const auto o = adapt_and_write(r);
  const nlohmann::json& log = o.log;
  // (a) ground-truth-length features: the fixture's ground truth is one frame longer than the audio's.
  CHECK(log["reference_frames"] == want["reference_frames"]);
  CHECK(log["feature_frames"] == want["reference_frames"]);
  CHECK(want["reference_frames"] != want["natural_frames"]);
  CHECK(log["settings"]["protocol"] == "official");
  CHECK(log["settings"]["order"] == "shuffle");
  CHECK(log["settings"]["order_seed"] == 5);
  CHECK(log["settings"]["select"] == "best-val");
  CHECK(log["settings"]["val_every"] == 2);
  CHECK(log["validation"] == nlohmann::json({"FaceTalk_170731_00024_TA_sentence02"}));
  for (size_t k = 0; k < 2; ++k) {
    INFO("stage " << k);
    const auto& ws = want["stages"][k];
    const auto& gs = log["stages"][k];
    CHECK(gs["selected_epoch"] == ws["selected_epoch"]);
    CHECK(gs["epochs_run"] == ws["epochs_run"]);
    CHECK(rel_diff(gs["losses"].get<std::vector<double>>(), ws["losses"].get<std::vector<double>>()) < 1e-3);
    REQUIRE(gs["val_losses"].size() == ws["val_losses"].size());
    for (size_t e = 0; e < ws["val_losses"].size(); ++e) {
      CHECK(gs["val_losses"][e].is_null() == ws["val_losses"][e].is_null());
      if (!ws["val_losses"][e].is_null())
        CHECK(gs["val_losses"][e].get<double>() == Approx(ws["val_losses"][e].get<double>()).epsilon(1e-3));
    }
    CHECK(gs["val_loss_start"].get<double>() == Approx(ws["val_start"].get<double>()).epsilon(1e-3));
  }
  // The runner's features match PyTorch's to ~1e-5 (the same bound as the lipbench-protocol test).
  check_adapted_model(r.out, io::read_npz(dir + "/expected.npz"), 2, 1e-3);

  // The lipbench protocol on the same data differs (truncated features, given order, last epoch).
  auto l = dataset_request(dir, tmp / "b.safetensors");
  l.protocol = "lipbench";
  l.ref_sentences = "sentence01,sentence03,sentence04";
  l.epochs = "8,8";
  l.lr = 1e-3;
  const nlohmann::json log2 = pipeline::adapt_model(l).log;
  CHECK(log2["settings"]["protocol"] == "lipbench");
  CHECK(log2["feature_frames"] == want["natural_frames"]);
  CHECK(log2["trained_frames"] == want["natural_frames"]);
  CHECK(log2["stages"][1]["selected_epoch"] == 8);
  CHECK(log2["validation"].empty());

  // Validation sentences that are also references, or unknown, are refused naming the option.
  auto both = dataset_request(dir, tmp / "b.safetensors");
  both.ref_sentences = "sentence01,sentence02";
  both.val_sentences = "sentence02";
  CHECK_THAT(adapt_error(both), Contains("ref_sentences") && Contains("validation"));
  auto unknown = dataset_request(dir, tmp / "b.safetensors");
  unknown.ref_sentences = "sentence01";
  unknown.val_sentences = "sentence09";
  CHECK_THAT(adapt_error(unknown), Contains("val_sentences") && Contains("sentence09"));
  // refs N under the official protocol: the auto validation sentences (here the two highest of
  // the four) are held out of the draw, and a draw that cannot fit says so.
  auto draw = dataset_request(dir, tmp / "b.safetensors");
  draw.refs = 3;
  CHECK_THAT(adapt_error(draw), Contains("besides the validation sequences") && Contains("val_sentences none"));
}

TEST_CASE("adapt_model with cache_dropout: seeded, recorded, official protocol only", "[pipeline][adapt][official]") {
  const std::string dir = test::fixture("adapt/dataset_official");
  test::require_fixture(dir + "/model.safetensors");
  test::ScratchDir tmp("adapt-inproc-dropout");
  auto run = [&](double dropout, uint64_t seed, const std::string& out) {
    auto r = dataset_request(dir, tmp / out);
    r.ref_sentences = "sentence01,sentence03";
    r.val_sentences = "sentence02";
    r.epochs = "4,4";
    r.lr = 1e-3;
    r.cache_dropout = dropout;
    r.seed = seed;
    adapt_and_write(r);
    return test::slurp(tmp / out);
  };
  const std::string off = run(0, 0, "off.safetensors");
  const std::string a = run(0.1, 3, "a.safetensors");
  const std::string b = run(0.1, 3, "b.safetensors");
  const std::string c = run(0.1, 4, "c.safetensors");
  CHECK(a == b);    // the same seed: the same masks, the same model
  CHECK(a != off);  // dropout changed the cached features
  CHECK(a != c);    // another seed, other masks
  CHECK(test::read_json(tmp / "a.safetensors.log.json")["settings"]["cache_dropout"] == 0.1);
  // Only the official protocol has the quirk; a probability outside [0, 1) is refused.
  auto r = dataset_request(dir, tmp / "x.safetensors");
  r.ref_sentences = "sentence01,sentence03";
  r.val_sentences = "sentence02";
  r.protocol = "lipbench";
  r.cache_dropout = 0.1;
  CHECK_THAT(adapt_error(r), Contains("cache_dropout") && Contains("protocol official"));
  r.protocol = "official";
  r.cache_dropout = 1;
  CHECK_THAT(adapt_error(r), Contains("cache_dropout: must be in [0, 1)"));
}

TEST_CASE("adapt_model under the official protocol refuses ground truth that cannot belong to the audio",
          "[pipeline][adapt][official]") {
  const std::string dir = test::fixture("adapt/dataset_official");
  test::require_fixture(dir + "/model.safetensors");
  test::ScratchDir tmp("adapt-inproc-mismatch");
  std::filesystem::copy(dir + "/data", tmp / "data", std::filesystem::copy_options::recursive);
  // sentence03's motion replaced by one twice as long (60 fps frames): the features would be
  // stretched over a motion that is not the recording's.
  const std::string f = tmp / "data/vertices_npy/FaceTalk_170731_00024_TA_sentence03.npy";
  const io::NdArray g = io::read_npy(f);
  const std::vector<float> v = g.to_float();
  std::vector<float> twice(v);
  twice.insert(twice.end(), v.begin(), v.end());
  std::vector<int64_t> shape = g.shape;
  shape[0] *= 2;
  io::write_npy(f, twice.data(), shape);
  auto r = adapt_request(dir, tmp / "a.safetensors");
  r.data = tmp / "data";
  r.subject = "FaceTalk_170731_00024_TA";
  r.ref_sentences = "sentence01,sentence03";
  r.val_sentences = "sentence02";
  r.epochs = "1,1";
  CHECK_THAT(adapt_error(r), Contains("sentence03") && Contains("audio and motion do not fit"));
}

}  // namespace LIPBENCH_UNITY_ID
