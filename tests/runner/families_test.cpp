// runner::load_model and the family registry (runner/families.hpp): recognition of the three
// families from tensor names and shapes (names and sizes written here from the official code:
// EvelynFan/FaceFormer faceformer.py, Doubiiu/CodeTalker models/stage2.py and config/*/stage2.yaml,
// bala1144/Imitator), the unknown-architecture message, the wrapper prefixes, the Imitator family
// as a runner::Model (PyTorch's vertices, bit-identical to ImitatorModel) and a released-checkpoint-
// shaped Imitator file (nn_model. prefix, the released final layer name, sizes from the shapes).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "io/npy.hpp"
#include "io/safetensors.hpp"
#include "runner/families.hpp"
#include "runner/imitator.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

std::vector<float> npy(const std::string& path) { return io::read_npy(path).to_float(); }
std::string case_dir(const std::string& name) { return test::fixture("imitator/" + name); }

/// A table of shapes only (recognition reads no data).
runner::TensorTable table(const std::vector<std::pair<std::string, std::vector<int64_t>>>& shapes) {
  runner::TensorTable t;
  t.path = "x.pth";
  for (const auto& [n, s] : shapes) t.tensors[n] = io::TensorView{n, "F32", s, nullptr, 0};
  return t;
}

/// The tensors of FaceFormer's state_dict (faceformer.py: audio_feature_map Linear(768, fd),
/// vertice_map Linear(vd, fd), PPE's buffer pe (1, period·(600//period + 1), fd), one decoder
/// layer with dim_feedforward 2·fd, vertice_map_r Linear(fd, vd), obj_vector Linear(n, fd, no bias)).
std::vector<std::pair<std::string, std::vector<int64_t>>> faceformer(int64_t vd, int64_t fd, int64_t period, int64_t n) {
  return {{"audio_encoder.feature_projection.projection.weight", {768, 512}},
          {"audio_feature_map.weight", {fd, 768}},
          {"audio_feature_map.bias", {fd}},
          {"vertice_map.weight", {fd, vd}},
          {"vertice_map.bias", {fd}},
          {"PPE.pe", {1, period * (600 / period + 1), fd}},
          {"transformer_decoder.layers.0.linear1.weight", {2 * fd, fd}},
          {"vertice_map_r.weight", {vd, fd}},
          {"vertice_map_r.bias", {vd}},
          {"obj_vector.weight", {fd, n}}};
}

/// CodeTalker stage 2 (stage2.py: feat_map Linear(fd, face_quan_num·zquant_dim, no bias),
/// learnable_style_emb Embedding(n, fd); stage2.yaml: feature_dim 1024, BIWI 8·128, VOCASET 16·64).
std::vector<std::pair<std::string, std::vector<int64_t>>> codetalker(int64_t vd, int64_t period, int64_t n) {
  return {{"audio_encoder.feature_projection.projection.weight", {768, 512}},
          {"audio_feature_map.weight", {1024, 768}},
          {"vertice_map.weight", {1024, vd}},
          {"PPE.pe", {1, period * (600 / period + 1), 1024}},
          {"transformer_decoder.layers.0.linear1.weight", {2048, 1024}},
          {"feat_map.weight", {1024, 1024}},
          {"learnable_style_emb.weight", {n, 1024}}};
}

}  // namespace

TEST_CASE("recognise: each family from its own tensors, the dataset from the shapes", "[runner][families]") {
  using runner::recognise;
  auto r = recognise(table(faceformer(15069, 64, 30, 8)));
  CHECK(r.arch == "faceformer");
  CHECK(r.dataset == "vocaset");
  CHECK_THAT(r.reason, Catch::Contains("vertice_map_r.weight") && Catch::Contains("vertice_dim 15069"));
  r = recognise(table(faceformer(70110, 128, 25, 6)));
  CHECK(r.arch == "faceformer");
  CHECK(r.dataset == "biwi");
  // Reduced sizes (test checkpoints): the period of PPE.pe (625 rows = 25 · 25) says BIWI.
  r = recognise(table(faceformer(30, 16, 25, 3)));
  CHECK(r.dataset == "biwi");
  CHECK_THAT(r.reason, Catch::Contains("625 rows"));
  r = recognise(table(faceformer(30, 16, 30, 3)));
  CHECK(r.dataset == "vocaset");
  // No PPE: the number of training subjects (6 = BIWI's), then FaceFormer's feature_dim (64 = VOCASET's).
  auto ff = faceformer(30, 16, 30, 6);
  ff.erase(ff.begin() + 5);
  CHECK(recognise(table(ff)).dataset == "biwi");
  ff = faceformer(30, 64, 30, 5);
  ff.erase(ff.begin() + 5);
  CHECK(recognise(table(ff)).dataset == "vocaset");
  ff = faceformer(30, 32, 30, 5);
  ff.erase(ff.begin() + 5);
  r = recognise(table(ff));
  CHECK(r.arch == "faceformer");
  CHECK(r.dataset.empty());
  CHECK_THAT(r.reason, Catch::Contains("--dataset"));
  r = recognise(table(codetalker(70110, 25, 6)));
  CHECK(r.arch == "codetalker");
  CHECK(r.dataset == "biwi");
  r = recognise(table(codetalker(15069, 30, 8)));
  CHECK(r.arch == "codetalker");
  CHECK(r.dataset == "vocaset");
  // Imitator (MODEL.md's names, or the released checkpoint's final layer name): VOCASET always.
  r = recognise(table({{"audio_encoder.feature_projection.projection.weight", {768, 512}},
                       {"vertice_map_r.decoder.0.weight", {64, 64}},
                       {"vertice_map_r.decoder.final_out_layer.weight", {15069, 64}},
                       {"obj_vector.weight", {64, 8}}}));
  CHECK(r.arch == "imitator");
  CHECK(r.dataset == "vocaset");
  // --arch / --dataset are taken as given; unknown names are refused naming the flag.
  runner::LoadOptions o;
  o.arch = "codetalker";
  o.dataset = "vocaset";
  r = recognise(table(faceformer(70110, 128, 25, 6)), o);
  CHECK(r.arch == "codetalker");
  CHECK(r.dataset == "vocaset");
  o.arch = "wav2lip";
  auto e = test::catch_error([&] { recognise(table(faceformer(70110, 128, 25, 6)), o); });
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::StartsWith("arch: 'wav2lip'") && Catch::Contains("imitator, faceformer, codetalker"));
  o.arch.clear();
  o.dataset = "multiface";
  e = test::catch_error([&] { recognise(table(faceformer(70110, 128, 25, 6)), o); });
  CHECK_THAT(e.what, Catch::StartsWith("dataset: 'multiface'"));
}

TEST_CASE("an unknown architecture names the nearest family and the tensors that do not fit", "[runner][families]") {
  // FaceFormer's tensors without vertice_map_r, plus two of another model.
  auto shapes = faceformer(15069, 64, 30, 8);
  shapes.erase(shapes.begin() + 7, shapes.begin() + 9);
  shapes.push_back({"lip_head.weight", {3, 64}});
  shapes.push_back({"lip_head.bias", {3}});
  const runner::Recognition r = runner::recognise(table(shapes));
  CHECK(r.arch.empty());
  CHECK_THAT(r.reason, Catch::Contains("not a checkpoint of a known architecture") && Catch::Contains("nearest: faceformer") &&
                           Catch::Contains("it lacks vertice_map_r.weight") &&
                           Catch::Contains("tensors that do not fit it: lip_head.bias [3], lip_head.weight [3, 64]"));
  // CodeTalker's stage-1 VQ-VAE given as the model: said so.
  const runner::Recognition vq = runner::recognise(
      table({{"encoder.vertice_mapping.0.weight", {1024, 70110}}, {"quantize.embedding.weight", {256, 128}}}));
  CHECK(vq.arch.empty());
  CHECK_THAT(vq.reason, Catch::Contains("CodeTalker stage-1 VQ-VAE") && Catch::Contains("--vqvae"));
  CHECK(runner::recognise(table({})).reason == "holds no tensors");

  // Through load_model: exit-2 errors naming the file.
  test::ScratchDir dir("families-unknown");
  std::vector<io::TensorToWrite> w;
  for (const auto& [n, s] : shapes) {
    int64_t k = 1;
    for (int64_t d : s) k *= d;
    if (k < 100000) w.push_back({n, s, std::vector<float>(static_cast<size_t>(k), 0.5f)});
  }
  io::write_safetensors(dir / "odd.safetensors", w);
  auto e = test::catch_error([&] { runner::load_model(dir / "odd.safetensors"); });
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::StartsWith(dir / "odd.safetensors: not a checkpoint of a known architecture") &&
                         Catch::Contains("nearest: faceformer"));
  // A family without a runner in this build, a file that is no weights file, a missing file.
  runner::LoadOptions o;
  o.arch = "faceformer";
  if (!runner::find_family("faceformer")->load) {
    e = test::catch_error([&] { runner::load_model(dir / "odd.safetensors", o); });
    CHECK_THAT(e.what, Catch::Contains("no faceformer runner"));
  }
  std::ofstream(dir / "t.npy") << "\x93NUMPY";
  e = test::catch_error([&] { runner::load_model(dir / "t.npy"); });
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::StartsWith(dir / "t.npy: is not a weights file"));
  CHECK_THAT(test::catch_error([&] { runner::load_model(dir / "none.pth"); }).what,
             Catch::Equals(dir / "none.pth: no such file"));
}

TEST_CASE("load_model: an Imitator file is a runner::Model with PyTorch's vertices, bit-identical to ImitatorModel",
          "[runner][families]") {
  for (const char* name : {"const_c2_1s", "style_token_c5", "param_names"}) {
    CAPTURE(name);
    const std::string dir = case_dir(name);
    auto meta = test::read_json(dir + "/case.json");
    const int cond = meta["condition"].get<int>();
    std::unique_ptr<runner::Model> m = runner::load_model(dir + "/model.safetensors");
    CHECK(m->arch() == "imitator");
    CHECK(m->dataset() == "vocaset");
    CHECK(m->fps() == 30.0);
    CHECK(m->num_conditions() == 8);
    CHECK(m->files() == std::vector<std::string>{dir + "/model.safetensors"});
    REQUIRE(runner::as_imitator(*m) != nullptr);
    std::vector<float> audio = npy(dir + "/audio.npy"), templ = npy(dir + "/template.npy");
    CHECK(m->output_frames(audio.size()) == meta["t30"].get<int>());
    std::vector<float> got = m->predict(audio.data(), audio.size(), templ.data(), cond);
    std::vector<float> want = npy(dir + "/vertices.npy");  // PyTorch (tools/reference_imitator.py)
    REQUIRE(got.size() == want.size());
    double d = 0;
    for (size_t i = 0; i < got.size(); ++i) d = std::max(d, std::abs(double(got[i]) - want[i]));
    CHECK(d <= 2e-5);
    runner::ImitatorModel direct = runner::ImitatorModel::load(dir + "/model.safetensors");
    std::vector<float> same = direct.predict(audio.data(), audio.size(), templ.data(), cond);
    CHECK(std::memcmp(same.data(), got.data(), got.size() * sizeof(float)) == 0);
    auto e = test::catch_error([&] { m->predict(audio.data(), audio.size(), templ.data(), 8); });
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::StartsWith("condition:"));
  }
}

TEST_CASE("read_imitator_yaml reads the keys of model.params.nn_model_cfg.params", "[runner][families]") {
  test::ScratchDir dir("families-yaml");
  {
    std::ofstream f(dir / "a.yaml");
    f << "lightning:\n  trainer:\n    max_epochs: 2   # comment\n"
         "model:\n  target: imitator.pl_trainer.Imitator\n  params:\n    monitor: val/net_loss\n"
         "    nn_model_cfg:\n      target: imitator.models.nn_model.imitator\n      params:\n"
         "        dataset: \"vocaset\"\n        vertice_dim: 15069\n        feature_dim: 64 # fd\n"
         "        train_subjects: \"A B #C\"\n        fixed_channel: True\n        layers: [1, 2, 3]\n"
         "        names:\n        - x\n        - 'y'\n    loss_cfg:\n      vertice_dim: 7\n";
  }
  const auto p = runner::read_imitator_yaml(dir / "a.yaml");
  CHECK(p == std::map<std::string, std::string>{{"dataset", "vocaset"}, {"vertice_dim", "15069"}, {"feature_dim", "64"},
                                                 {"train_subjects", "A B #C"}, {"fixed_channel", "True"},
                                                 {"layers", "1 2 3"}, {"names", "x y"}});
  std::ofstream(dir / "b.yaml") << "model:\n  params:\n    other: 1\n";
  auto e = test::catch_error([&] { runner::read_imitator_yaml(dir / "b.yaml"); });
  CHECK(e.kind == "FormatError");
  CHECK_THAT(e.what, Catch::Contains("no model.params.nn_model_cfg.params section"));
  std::ofstream(dir / "c.yaml") << "model:\n  params:\n    nn_model_cfg:\n      params:\n        a: \"open\n";
  CHECK_THAT(test::catch_error([&] { runner::read_imitator_yaml(dir / "c.yaml"); }).what, Catch::Contains("line 5: unterminated"));
}

TEST_CASE("a released-checkpoint-shaped Imitator file runs directly: nn_model. prefix, sizes from the shapes",
          "[runner][families]") {
  // The released layout (tools/export_imitator.py's docstring): every network tensor under
  // nn_model., the final layer inside the Sequential, PPE.pe kept, no lipbench metadata; here
  // written from a fixture model (tiny preset, first_token "style" as the exporter writes).
  const std::string src = case_dir("style_token_c5");
  test::ScratchDir dir("families-released");
  io::SafeTensors st = io::SafeTensors::open(src + "/model.safetensors");
  std::vector<io::TensorToWrite> w;
  for (const auto& [name, v] : st.tensors()) {
    std::string n = name;
    if (n.rfind("vertice_map_r.final_out_layer.", 0) == 0) n = "vertice_map_r.decoder.final_out_layer." + n.substr(30);
    w.push_back({"nn_model." + n, v.shape, v.to_float()});
  }
  w.push_back({"nn_model.PPE.pe", {1, 630, 16}, std::vector<float>(630 * 16, 0.25f)});
  w.push_back({"custom_loss.lip_mask", {1, 150}, std::vector<float>(150, 1.0f)});  // outside the network: dropped
  io::write_safetensors(dir / "released.safetensors", w);
  const runner::TensorTable t = runner::read_tensor_table(dir / "released.safetensors");
  CHECK(t.tensors.count("audio_feature_map.weight") == 1);
  CHECK(t.tensors.count("PPE.pe") == 1);
  CHECK(t.tensors.count("custom_loss.lip_mask") == 0);
  for (const auto& [n, v] : t.tensors) CHECK(n.rfind("nn_model.", 0) != 0);

  std::ofstream(dir / "config.yaml")
      << "model:\n  params:\n    nn_model_cfg:\n      params:\n        dataset: vocaset\n        num_dec_layers: 5\n"
         "        fixed_channel: True\n        style_concat: False\n"
         "        train_subjects: \"S0 S1 S2 S3 S4 S5 S6 S7\"\n";
  // The tiny encoder has 4 heads, not wav2vec2-base's hidden_size / 64: the wav2vec2 config says so.
  std::ofstream(dir / "w2v.json") << R"({"num_attention_heads": 4, "conv_stride": [5, 2, 2, 2, 2, 2, 2]})";
  runner::LoadOptions o;
  o.config = dir / "config.yaml" + "," + dir / "w2v.json";
  std::unique_ptr<runner::Model> m = runner::load_model(dir / "released.safetensors", o);
  CHECK(m->arch() == "imitator");
  CHECK(m->train_subjects() == std::vector<std::string>{"S0", "S1", "S2", "S3", "S4", "S5", "S6", "S7"});
  const runner::ImitatorConfig& c = runner::as_imitator(*m)->config();
  CHECK(c.first_token == "style");
  CHECK(c.hidden_size == 32);
  CHECK(c.num_heads == 4);
  CHECK(c.vertice_dim == 150);
  CHECK(c.feature_dim == 16);
  CHECK(c.pos_conv_groups == 4);
  auto meta = test::read_json(src + "/case.json");
  std::vector<float> audio = npy(src + "/audio.npy"), templ = npy(src + "/template.npy");
  std::vector<float> got = m->predict(audio.data(), audio.size(), templ.data(), meta["condition"].get<int>());
  std::vector<float> want = npy(src + "/vertices.npy");
  REQUIRE(got.size() == want.size());
  double d = 0;
  for (size_t i = 0; i < got.size(); ++i) d = std::max(d, std::abs(double(got[i]) - want[i]));
  CHECK(d <= 2e-5);

  // The yaml's checks, as export_imitator.py's.
  std::ofstream(dir / "bad.yaml") << "model:\n  params:\n    nn_model_cfg:\n      params:\n        train_subjects: \"A B\"\n";
  o.config = dir / "bad.yaml" + "," + dir / "w2v.json";
  auto e = test::catch_error([&] { runner::load_model(dir / "released.safetensors", o); });
  CHECK(e.kind == "FormatError");
  CHECK_THAT(e.what, Catch::StartsWith(dir / "bad.yaml: train_subjects names 2 subjects, the checkpoint has 8"));
  std::ofstream(dir / "concat.yaml") << "model:\n  params:\n    nn_model_cfg:\n      params:\n        style_concat: True\n";
  o.config = dir / "concat.yaml";
  CHECK_THAT(test::catch_error([&] { runner::load_model(dir / "released.safetensors", o); }).what,
             Catch::Contains("style_concat: True is not supported"));
  // --config on a lipbench model file (its config is in the metadata) is refused.
  o.config = dir / "config.yaml";
  e = test::catch_error([&] { runner::load_model(src + "/model.safetensors", o); });
  CHECK_THAT(e.what, Catch::StartsWith("config:"));
  // A missing tensor of the family is named (whisper-style).
  w.erase(std::remove_if(w.begin(), w.end(), [](const io::TensorToWrite& x) { return x.name == "nn_model.audio_feature_map.bias"; }),
          w.end());
  io::write_safetensors(dir / "missing.safetensors", w);
  o.config = dir / "w2v.json";
  e = test::catch_error([&] { runner::load_model(dir / "missing.safetensors", o); });
  CHECK(e.kind == "FormatError");
  CHECK_THAT(e.what, Catch::StartsWith(dir / "missing.safetensors: tensor 'audio_feature_map.bias' is missing"));
}

TEST_CASE("Imitator's Lightning .ckpt (torch.save) runs directly, equal to PyTorch's vertices", "[runner][families][torch]") {
  // tools/fixtures/imitator_fixtures.py's ckpt case: torch.save of {"state_dict": nn_model.*, the
  // released final layer name, PPE.pe, masked_spec_embed; "epoch", "hyper_parameters", ...}, its
  // yaml in the released layout and the wav2vec2 config.json (4 encoder heads).
  const std::string dir = case_dir("ckpt");
  REQUIRE(std::filesystem::exists(dir + "/model.ckpt"));
  runner::LoadOptions o;
  o.config = dir + "/config.yaml," + dir + "/wav2vec_config.json";
  std::unique_ptr<runner::Model> m = runner::load_model(dir + "/model.ckpt", o);
  const runner::Recognition rec_file = runner::recognise_file(dir + "/model.ckpt");
  CHECK(rec_file.arch == "imitator");
  CHECK(rec_file.dataset == "vocaset");
  CHECK(m->arch() == "imitator");
  CHECK(m->train_subjects().size() == 8);
  CHECK(m->train_subjects()[2] == "FaceTalk_170725_00137_TA");
  const runner::ImitatorConfig& c = runner::as_imitator(*m)->config();
  CHECK(c.first_token == "style");
  CHECK(c.num_heads == 4);
  auto meta = test::read_json(dir + "/case.json");
  std::vector<float> audio = npy(dir + "/audio.npy"), templ = npy(dir + "/template.npy");
  std::vector<float> got = m->predict(audio.data(), audio.size(), templ.data(), meta["condition"].get<int>());
  std::vector<float> want = npy(dir + "/vertices.npy");
  REQUIRE(got.size() == want.size());
  double d = 0;
  for (size_t i = 0; i < got.size(); ++i) d = std::max(d, std::abs(double(got[i]) - want[i]));
  CHECK(d <= 2e-5);
  // The sizes in the tensors need no --config; the yaml's names and the heads do.
  std::unique_ptr<runner::Model> bare = runner::load_model(dir + "/model.ckpt");
  CHECK(bare->train_subjects().empty());
  CHECK(runner::as_imitator(*bare)->config().hidden_size == 32);
  CHECK(runner::as_imitator(*bare)->config().num_heads == 1);  // hidden_size / 64, at least 1 (export_imitator.py)

  // The command line: --config twice, the condition by the yaml's name; exit 2 for a bad --arch.
  test::ScratchDir tmp("families-ckpt");
  auto r = test::lipbench("run --model " + dir + "/model.ckpt --config " + dir + "/config.yaml --config " + dir +
                          "/wav2vec_config.json --audio " + dir + "/audio.wav --template " + dir +
                          "/template.npy --condition " + m->train_subjects()[static_cast<size_t>(meta["condition"].get<int>())] +
                          " --quiet --out " + tmp / "p.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::vector<float> cli = npy(tmp / "p.npy");
  REQUIRE(cli.size() == got.size());
  CHECK(std::memcmp(cli.data(), got.data(), got.size() * sizeof(float)) == 0);
  const nlohmann::json rec = test::read_json(tmp / "p.npy.run.json");
  CHECK(rec.at("arch") == "imitator");
  CHECK(rec.at("model").at("first_token") == "style");
  CHECK_THAT(rec.at("model").at("first_token_source").get<std::string>(), Catch::StartsWith("inferred"));
  CHECK(rec.at("weights")[0].at("sha256") == rec.at("model").at("sha256"));
  r = test::lipbench("run --model " + dir + "/model.ckpt --arch wav2lip --audio " + dir + "/audio.wav --template " + dir +
                     "/template.npy --out " + tmp / "q.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("--arch: 'wav2lip' is not a model family"));
  CHECK_FALSE(std::filesystem::exists(tmp / "q.npy"));
}

TEST_CASE("recognition of torch.save files: FaceFormer's and CodeTalker's module layout, wrapper prefixes",
          "[runner][families][torch]") {
  // Modules with the attribute names of faceformer.py's Faceformer and stage2.py's CodeTalker
  // (torch names the tensors), reduced sizes, the periodic positional encoding's buffer as
  // PeriodicPositionalEncoding registers it; saved as the repositories save them: FaceFormer's
  // torch.save(model.state_dict()), CodeTalker's {'epoch', 'state_dict'} from a DataParallel model.
  test::ScratchDir dir("families-torch");
  const std::string script = dir / "make.py";
  std::ofstream(script) << R"PY(
import sys, torch, torch.nn as nn
out = sys.argv[1]
class PPE(nn.Module):
    def __init__(self, d, period, max_seq_len=600):
        super().__init__()
        self.register_buffer('pe', torch.zeros(1, period * (max_seq_len // period + 1), d))
class Enc(nn.Module):
    def __init__(self):
        super().__init__()
        self.feature_projection = nn.Module()
        self.feature_projection.projection = nn.Linear(8, 12)
def common(m, vd, fd, period):
    m.audio_encoder = Enc()
    m.audio_feature_map = nn.Linear(12, fd)
    m.vertice_map = nn.Linear(vd, fd)
    m.PPE = PPE(fd, period)
    m.transformer_decoder = nn.TransformerDecoder(
        nn.TransformerDecoderLayer(d_model=fd, nhead=4, dim_feedforward=2 * fd, batch_first=True), num_layers=1)
ff = nn.Module(); common(ff, 30, 16, 25)
ff.vertice_map_r = nn.Linear(16, 30)
ff.obj_vector = nn.Linear(6, 16, bias=False)
torch.save(ff.state_dict(), out + '/ff_biwi.pth')
ct = nn.Module(); common(ct, 30, 16, 30)
ct.feat_map = nn.Linear(16, 4 * 8, bias=False)
ct.learnable_style_emb = nn.Embedding(8, 16)
torch.save({'epoch': 3, 'state_dict': nn.DataParallel(ct).state_dict()}, out + '/ct_voca.pth.tar')
)PY";
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + script + " " + dir.path.string());
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  runner::Recognition ff = runner::recognise_file(dir / "ff_biwi.pth");
  CHECK(ff.arch == "faceformer");
  CHECK(ff.dataset == "biwi");
  const runner::TensorTable ct_table = runner::read_tensor_table(dir / "ct_voca.pth.tar");
  CHECK(ct_table.tensors.count("learnable_style_emb.weight") == 1);  // "module." removed
  CHECK(ct_table.tensors.count("transformer_decoder.layers.0.linear1.weight") == 1);
  runner::Recognition ct = runner::recognise(ct_table);
  CHECK(ct.arch == "codetalker");
  CHECK(ct.dataset == "vocaset");
  CHECK_THAT(ct.reason, Catch::Contains("630 rows"));
}

}  // namespace LIPBENCH_UNITY_ID
