// pipeline::run, in process (the job of `lipbench run`): dataset mode's condition rules (FaceFormer
// main.py test() and CodeTalker main/test_pred.py: a subject seen in training on itself, an unseen
// one on every training subject, `<seq>_condition_<subject>.npy`; Imitator's test_model_voca.py:
// one condition, `<seq>.npy`), the run record's new keys, the refusals, and eval reading the files.
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "io/safetensors.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/leaderboard.hpp"
#include "pipeline/run.hpp"
#include "runner/imitator.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
namespace fs = std::filesystem;

namespace {

/// The synthetic tiny set (V = 400; train: subjects 1, 2; val: 3; test: 4) and two Imitator models
/// for it made from the committed tiny model (its final layer cut to 400 vertices): `named`, whose
/// config names its 4 training subjects (subjects 1 and 2, and two not in the data), and `plain`,
/// whose config names none.
struct Setup {
  test::ScratchDir dir{"pipeline-run"};
  std::string data, named, plain;
  const std::vector<std::string> names{"SynthTalk_000001_TA", "SynthTalk_000002_TA", "Other_A", "Other_B"};
  Setup() {
    data = dir / "tiny";
    auto r = test::lipbench("synth --preset tiny --out " + data + " -q");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    named = dir / "named.safetensors";
    plain = dir / "plain.safetensors";
    io::SafeTensors st = io::SafeTensors::open(test::kTinyModel);
    std::vector<io::TensorToWrite> w;
    for (const auto& [name, v] : st.tensors()) {
      io::TensorToWrite t{name, v.shape, v.to_float()};
      if (name == "vertice_map_r.final_out_layer.weight") {
        t.shape[0] = 1200;
        t.data.resize(1200 * static_cast<size_t>(v.shape[1]));
      } else if (name == "vertice_map_r.final_out_layer.bias") {
        t.shape[0] = 1200;
        t.data.resize(1200);
      }
      w.push_back(std::move(t));
    }
    nlohmann::json cfg = nlohmann::json::parse(st.metadata().at("config"));
    cfg["vertice_dim"] = 1200;
    io::write_safetensors(plain, w, {{"format", "lipbench-imitator-v1"}, {"config", cfg.dump()}});
    cfg["train_subjects"] = names;
    io::write_safetensors(named, w, {{"format", "lipbench-imitator-v1"}, {"config", cfg.dump()}});
  }
};

Setup& setup() {
  static Setup s;
  return s;
}

pipeline::RunRequest request(const std::string& model, const std::string& split, const std::string& out) {
  pipeline::RunRequest q;
  q.model = model;
  q.data = setup().data;
  q.split = split;
  q.out = out;
  q.threads = 2;
  q.progress = false;
  q.command_line = "test";
  return q;
}

std::set<std::string> npy_files(const std::string& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".npy") s.insert(e.path().filename().string());
  return s;
}

/// `sha256sum`'s digest of a file (an implementation other than lipbench's).
std::string sha256sum(const std::string& path) {
  auto r = test::run("sha256sum '" + path + "'");
  REQUIRE(r.exit_code == 0);
  return r.out.substr(0, 64);
}

}  // namespace

TEST_CASE("run --data without --condition: FaceFormer's and CodeTalker's rule gives <seq>_condition_<subject>.npy",
          "[pipeline][run]") {
  Setup& s = setup();
  // The test subject (SynthTalk_000004_TA) is none of the model's training subjects: one file per
  // training subject, each the prediction of that condition.
  pipeline::RunRequest q = request(s.named, "test", s.dir / "rule_test");
  q.condition_rule = pipeline::kRuleSeenSelf;
  const pipeline::RunSummary sum = pipeline::run(q);
  const std::string id = "SynthTalk_000004_TA_sentence21";
  const std::set<std::string> want{id + "_condition_SynthTalk_000001_TA.npy", id + "_condition_SynthTalk_000002_TA.npy",
                                   id + "_condition_Other_A.npy", id + "_condition_Other_B.npy"};
  CHECK(npy_files(q.out) == want);
  CHECK(sum.files.size() == 4);
  for (int k = 0; k < 4; ++k) {
    CAPTURE(k);
    pipeline::RunRequest one = request(s.named, "test", s.dir / ("fixed_test_" + std::to_string(k)));
    one.condition = std::to_string(k);
    pipeline::run(one);
    CHECK(npy_files(one.out) == std::set<std::string>{id + ".npy"});
    CHECK(test::slurp(one.out + "/" + id + ".npy") ==
          test::slurp(q.out + "/" + id + "_condition_" + s.names[static_cast<size_t>(k)] + ".npy"));
  }
  // The train split's subjects are training subjects: each on itself.
  pipeline::RunRequest tr = request(s.named, "train", s.dir / "rule_train");
  tr.condition_rule = pipeline::kRuleSeenSelf;
  pipeline::run(tr);
  std::set<std::string> self;
  for (const char* subj : {"SynthTalk_000001_TA", "SynthTalk_000002_TA"})
    for (const char* sent : {"sentence01", "sentence02"})
      self.insert(std::string(subj) + "_" + sent + "_condition_" + subj + ".npy");
  CHECK(npy_files(tr.out) == self);
  pipeline::RunRequest one = request(s.named, "train", s.dir / "fixed_train_1");
  one.condition = "SynthTalk_000002_TA";
  pipeline::run(one);
  CHECK(test::slurp(one.out + "/SynthTalk_000002_TA_sentence01.npy") ==
        test::slurp(tr.out + "/SynthTalk_000002_TA_sentence01_condition_SynthTalk_000002_TA.npy"));

  // The record names the rule, the subjects and where they came from.
  const nlohmann::json rec = test::read_json(q.out + "/run.json");
  CHECK(rec.at("conditions").at("rule") == "seen-self-unseen-all");
  CHECK(rec.at("conditions").at("chosen_by") == "--condition-rule");
  CHECK(rec.at("conditions").at("train_subjects") == s.names);
  CHECK(rec.at("conditions").at("train_subjects_source") == "model config (train_subjects)");
  CHECK(rec.at("conditions").at("files") == 4);
  CHECK(rec.at("style") == "rule:seen-self-unseen-all");
  CHECK(rec == sum.record);
}

TEST_CASE("run --data: Imitator's own rule is one condition (2), <seq>.npy, equal to ImitatorModel::predict",
          "[pipeline][run]") {
  Setup& s = setup();
  pipeline::RunRequest q = request(s.plain, "test", s.dir / "imitator_default");
  const pipeline::RunSummary sum = pipeline::run(q);
  const std::string id = "SynthTalk_000004_TA_sentence21";
  CHECK(npy_files(q.out) == std::set<std::string>{id + ".npy"});
  const nlohmann::json rec = test::read_json(q.out + "/run.json");
  CHECK(rec.at("style") == "2");
  CHECK(rec.at("arch") == "imitator");
  CHECK(rec.at("dataset") == "vocaset");
  CHECK(rec.at("fps") == 30.0);
  CHECK(rec.at("conditions").at("rule") == "fixed");
  CHECK_THAT(rec.at("conditions").at("chosen_by").get<std::string>(), Catch::Contains("imitator/test/test_model_voca.py"));
  REQUIRE(rec.at("weights").size() == 1);
  CHECK(rec.at("weights")[0].at("path") == s.plain);
  CHECK(rec.at("weights")[0].at("sha256") == sha256sum(s.plain));
  CHECK(rec.at("model").at("sha256") == sha256sum(s.plain));
  CHECK(rec.at("model").at("first_token") == "zeros");  // the keys of before are kept
  CHECK(rec.at("inputs").at("sequences") == 1);
  // The same bytes as ImitatorModel::predict (style by one-hot column) on the data's audio at 16 kHz.
  runner::ImitatorModel m = runner::ImitatorModel::load(s.plain);
  io::LoadOptions lo;
  lo.load_audio = true;
  lo.load_regions = false;
  const Dataset d = io::load_dataset(s.data, lo);
  const Sequence& seq = d.sequences.at(id);
  const std::vector<float> x = io::resample_samples(seq.audio, seq.sample_rate, 16000);
  const std::vector<float> want = m.predict(x.data(), x.size(), d.templates.at(seq.subject).positions.data(), 2);
  io::NdArray got = io::read_npy(q.out + "/" + id + ".npy");
  REQUIRE(got.shape == std::vector<int64_t>{static_cast<int64_t>(want.size() / 1200), 1200});
  CHECK(std::memcmp(got.to_float().data(), want.data(), want.size() * sizeof(float)) == 0);
  CHECK(sum.frames == got.shape[0]);

  // With the mini split's names (the model's config names none): every data subject is one of
  // them, so each is conditioned on itself.
  pipeline::RunRequest r = request(s.plain, "test", s.dir / "plain_rule");
  r.condition_rule = pipeline::kRuleSeenSelf;
  pipeline::run(r);
  CHECK(npy_files(r.out) == std::set<std::string>{id + "_condition_SynthTalk_000004_TA.npy"});
  const nlohmann::json rr = test::read_json(r.out + "/run.json");
  CHECK(rr.at("conditions").at("train_subjects_source") ==
        "lipbench synth --preset mini's training split (the model's config names no train_subjects)");
  pipeline::RunRequest c3 = request(s.plain, "test", s.dir / "plain_c3");
  c3.condition = "3";
  pipeline::run(c3);
  CHECK(test::slurp(c3.out + "/" + id + ".npy") == test::slurp(r.out + "/" + id + "_condition_SynthTalk_000004_TA.npy"));
}

TEST_CASE("run: the condition flags that contradict each other are refused before anything is written", "[pipeline][run]") {
  Setup& s = setup();
  auto refused = [&](pipeline::RunRequest q, const std::string& start) {
    auto e = test::catch_error([&] { pipeline::run(q); });
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::StartsWith(start));
    CHECK_FALSE(fs::exists(q.out));
  };
  pipeline::RunRequest q = request(s.named, "test", s.dir / "refused");
  q.condition = "1";
  q.condition_rule = pipeline::kRuleSeenSelf;
  refused(q, "condition: picks one condition for every sequence");
  q.condition.clear();
  q.condition_rule = "everyone";
  refused(q, "condition_rule: 'everyone' is not a rule");
  q.condition_rule = pipeline::kRuleSeenSelf;
  q.onehot = "0.5,0.5,0,0";
  refused(q, "subject_onehot: gives one style for every sequence");
  q = request(s.named, "test", s.dir / "refused");
  q.data.clear();
  q.audio = s.dir / "a.wav";
  q.templ = s.dir / "t.npy";
  q.condition_rule = pipeline::kRuleFixed;
  refused(q, "condition_rule: chooses the conditions of a dataset's sequences");
  q = request(s.named, "test", s.dir / "refused");
  q.arch = "faceformer";  // an Imitator file forced to FaceFormer: its tensors do not fit
  auto e = test::catch_error([&] { pipeline::run(q); });
  CHECK(e.kind == "FormatError");
  CHECK(e.what.find("tensor '") != std::string::npos);
  CHECK_FALSE(fs::exists(q.out));
}

TEST_CASE("eval scores the <seq>_condition_<subject>.npy folder run writes, each condition one item", "[pipeline][run]") {
  Setup& s = setup();
  const std::string out = s.dir / "rule_test";
  if (!fs::exists(out)) {
    pipeline::RunRequest q = request(s.named, "test", out);
    q.condition_rule = pipeline::kRuleSeenSelf;
    pipeline::run(q);
  }
  pipeline::EvalRequest r;
  r.data = s.data;
  r.pred = out;
  r.split = "test";
  r.metrics = "l2_face";
  r.no_sanity_checks = true;
  // Several conditions per sequence: refused without --condition (FORMATS.md), every one with all.
  auto e = test::catch_error([&] { pipeline::evaluate_predictions(r); });
  CHECK_THAT(e.what, Catch::Contains("several conditions") && Catch::Contains("condition all"));
  r.condition = "all";
  const pipeline::EvalRun all = pipeline::evaluate_predictions(r);
  REQUIRE(all.json.at("sequences").size() == 4);
  std::set<std::string> conditions;
  for (const auto& q : all.json.at("sequences")) conditions.insert(q.at("condition").get<std::string>());
  CHECK(conditions == std::set<std::string>(s.names.begin(), s.names.end()));
  // Each item is the score of its own file: the same as the one-condition folder of that subject.
  for (int k = 0; k < 4; ++k) {
    pipeline::EvalRequest one = r;
    one.condition = s.names[static_cast<size_t>(k)];
    const double v = pipeline::evaluate_predictions(one).json.at("metrics").at("l2_face").at("value").get<double>();
    const std::string fixed = s.dir / ("fixed_test_" + std::to_string(k));
    if (!fs::exists(fixed)) continue;
    pipeline::EvalRequest f = r;
    f.pred = fixed;
    f.condition.clear();
    CHECK(v == pipeline::evaluate_predictions(f).json.at("metrics").at("l2_face").at("value").get<double>());
  }
}

TEST_CASE("leaderboard --models runs each model on the split and scores it next to the baselines", "[pipeline][run][leaderboard]") {
  Setup& s = setup();
  pipeline::LeaderboardRequest r;
  r.data = s.data;
  r.split = "test";
  r.methods = {"static"};
  r.models = {{"tinyimi", s.named}};
  r.out = s.dir / "lb";
  r.metrics = "l2_face";
  r.threads = 2;
  r.progress = false;
  r.predictions.no_sanity_checks = true;
  const pipeline::LeaderboardResult res = pipeline::run_leaderboard(r);
  CHECK_THAT(res.markdown, Catch::Contains("tinyimi") && Catch::Contains("static"));
  const nlohmann::json lb = test::read_json(r.out + "/leaderboard.json");
  const nlohmann::json* row = nullptr;
  for (const auto& m : lb.at("methods"))
    if (m.at("name") == "tinyimi") row = &m;
  REQUIRE(row != nullptr);
  CHECK(row->at("kind") == "model");
  CHECK(row->at("model") == s.named);
  CHECK(row->at("sequences") == 1);  // Imitator's own rule: one condition per sequence
  // Its value is eval's of the same run.
  pipeline::RunRequest q = request(s.named, "test", s.dir / "lb_check");
  pipeline::run(q);
  pipeline::EvalRequest e;
  e.data = s.data;
  e.pred = q.out;
  e.split = "test";
  e.metrics = "l2_face";
  e.condition = "all";
  e.no_sanity_checks = true;
  const double want = pipeline::evaluate_predictions(e).json.at("metrics").at("l2_face").at("value").get<double>();
  const nlohmann::json mine = test::read_json(r.out + "/tinyimi.json");
  CHECK(mine.at("metrics").at("l2_face").at("value").get<double>() == want);
  // Bad entries are refused before any work.
  pipeline::LeaderboardRequest bad = r;
  bad.out = s.dir / "lb_bad";
  bad.models = {{"static", s.named}};
  CHECK_THAT(test::catch_error([&] { pipeline::run_leaderboard(bad); }).what, Catch::StartsWith("models: 'static' is the name of a baseline"));
  bad.models = {{"x", s.dir / "none.pth"}};
  CHECK_THAT(test::catch_error([&] { pipeline::run_leaderboard(bad); }).what, Catch::Contains("none.pth: no such file"));
}

// `lipbench run`'s job over the two families read from the official torch.save checkpoints: the
// predictions equal the official predict() outputs committed beside them (tools/fixtures/
// faceformer_official.py, codetalker_official.py), and run.json records the family, the set-up and
// both CodeTalker files (the VQ-VAE found beside the stage-2 model) with Python hashlib's SHA-256.
TEST_CASE("run: FaceFormer and CodeTalker checkpoints run from their .pth files and equal the official predict()",
          "[pipeline][run][faceformer][codetalker]") {
  test::ScratchDir dir("pipeline-run-families");
  const std::string src = LIPBENCH_SOURCE_DIR "/tests/fixtures/";
  struct Case {
    std::string family, model, audio, templ, condition, expected, arch, dataset;
    double fps;
    size_t files;
  };
  const std::vector<Case> cases = {
      {"faceformer", "faceformer/biwi.pth", "faceformer/audio_1s.wav", "faceformer/template_biwi.npy", "0",
       "faceformer/biwi_1s_c0.npy", "faceformer", "biwi", 25.0, 1},
      {"faceformer", "faceformer/vocaset.pth", "faceformer/audio_8s.wav", "faceformer/template_vocaset.npy", "3",
       "faceformer/vocaset_8s_c3.npy", "faceformer", "vocaset", 30.0, 1},
      {"codetalker", "codetalker/vocaset_stage2.pth.tar", "codetalker/audio_8s.wav", "codetalker/template_vocaset.npy",
       "3", "codetalker/vocaset_8s_c3.npy", "codetalker", "vocaset", 30.0, 2},
      {"codetalker", "codetalker/biwi_stage2.pth.tar", "codetalker/audio_8s.wav", "codetalker/template_biwi.npy", "2",
       "codetalker/biwi_8s_c2.npy", "codetalker", "biwi", 25.0, 2},
  };
  for (const Case& c : cases) {
    SECTION(c.model) {
      pipeline::RunRequest q;
      q.model = src + c.model;
      q.audio = src + c.audio;
      q.templ = src + c.templ;
      q.condition = c.condition;
      q.out = dir / "p.npy";
      q.progress = false;
      const pipeline::RunSummary s = pipeline::run(q);
      const io::NdArray got = io::read_npy(q.out);
      const io::NdArray want = io::read_npy(src + c.expected);
      REQUIRE(got.size() == want.size());
      const std::vector<float> g = got.to_float(), w = want.to_float();
      double worst = 0;
      for (size_t i = 0; i < g.size(); ++i) worst = std::max(worst, std::abs(static_cast<double>(g[i]) - w[i]));
      INFO(c.model << ": max abs " << worst);
      CHECK(worst <= 2e-7);
      const nlohmann::json rec = test::read_json(q.out + ".run.json");
      CHECK(rec["arch"] == c.arch);
      CHECK(rec["dataset"] == c.dataset);
      CHECK(rec["fps"].get<double>() == c.fps);
      REQUIRE(rec["weights"].size() == c.files);
      CHECK(rec["weights"][0]["sha256"] == test::hashlib_sha256(q.model));
      CHECK(rec["model"]["sha256"] == test::hashlib_sha256(q.model));
      if (c.files == 2) {
        std::string stage1 = q.model;
        stage1.replace(stage1.rfind("stage2"), 6, "stage1");
        CHECK(rec["weights"][1]["path"] == stage1);
        CHECK(rec["weights"][1]["sha256"] == test::hashlib_sha256(stage1));
      }
    }
  }
}

}  // namespace LIPBENCH_UNITY_ID
