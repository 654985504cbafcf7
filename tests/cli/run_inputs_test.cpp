// `lipbench run` inputs (docs/RUNNER.md "Usage"): --template templates.pkl --subject S, and
// --condition by a training subject's name (the model config's train_subjects, else a known
// training split such as lipbench synth's). Expected values are independent of the code under
// test: the templates are pickled by Python's own pickle (protocols 2 and 0) from numpy arrays
// that are also saved with np.save, so the pickle path must give the bytes of the .npy path; a
// subject's name must give the bytes of its index, which the test writes down from
// tools/models/README.md (SynthTalk_000001…4_TA → 0…3) or from the config it writes itself.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;
using test::slurp;

namespace {

/// 1 s of 16 kHz speech-like audio (wave + numpy), two templates of the tiny model's 1000
/// vertices as .npy (float64) and in templates.pkl (protocol 2) / templates_p0.pkl (protocol 0),
/// and a copy of the tiny model whose config names its training subjects.
struct RunInputs {
  test::ScratchDir dir{"run-inputs"};
  std::string wav = dir / "a.wav", a_npy = dir / "A.npy", b_npy = dir / "B.npy", pkl2 = dir / "templates.pkl",
              pkl0 = dir / "templates_p0.pkl", named = dir / "named.safetensors";
  RunInputs() {
    test::run_python_check(dir, R"PY(
import json, pickle, struct, sys, wave
import numpy as np
d = sys.argv[1]
rng = np.random.RandomState(3)
t = np.arange(16000) / 16000.0
x = 0.3 * np.sin(2 * np.pi * 180 * t) * (1 + np.sin(2 * np.pi * 3 * t)) + 0.05 * rng.standard_normal(t.size)
with wave.open(d + "/a.wav", "wb") as w:
    w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000)
    w.writeframes((x * 20000).astype("<i2").tobytes())
A = rng.standard_normal((1000, 3)) * 0.05
B = A + 0.01 + rng.standard_normal((1000, 3)) * 0.002
np.save(d + "/A.npy", A); np.save(d + "/B.npy", B)
tpl = {"SubjectA": A, "SubjectB": B}
with open(d + "/templates.pkl", "wb") as f: pickle.dump(tpl, f, protocol=2)
with open(d + "/templates_p0.pkl", "wb") as f: pickle.dump(tpl, f, protocol=0)
with open(d + "/one.pkl", "wb") as f: pickle.dump({"Only": B}, f, protocol=2)
# the tiny model with train_subjects in its config (safetensors: 8-byte length, header JSON, data)
src = open(sys.argv[2], "rb").read()
n = struct.unpack("<Q", src[:8])[0]
head = json.loads(src[8:8 + n])
cfg = json.loads(head["__metadata__"]["config"])
cfg["train_subjects"] = ["Dora", "Cleo", "Bert", "Abel"]
head["__metadata__"]["config"] = json.dumps(cfg)
h = json.dumps(head).encode()
h += b" " * ((8 - len(h) % 8) % 8)
open(d + "/named.safetensors", "wb").write(struct.pack("<Q", len(h)) + h + src[8 + n:])
)PY", dir.path.string() + " " + test::kTinyModel);
  }
  test::RunResult run(const std::string& args, const std::string& out) const {
    return test::lipbench("run --model " + test::kTinyModel + " --audio " + wav + " --quiet --threads 1 " + args + " --out " + out);
  }
};

}  // namespace

TEST_CASE("run --template templates.pkl --subject S predicts from that subject's template", "[cli][run][template]") {
  RunInputs in;
  auto r = in.run("--template " + in.a_npy, in.dir / "from_npy_A.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = in.run("--template " + in.b_npy, in.dir / "from_npy_B.npy");
  REQUIRE(r.exit_code == 0);
  const std::string want_a = slurp(in.dir / "from_npy_A.npy"), want_b = slurp(in.dir / "from_npy_B.npy");
  REQUIRE(want_a != want_b);
  for (const std::string& pkl : {in.pkl2, in.pkl0}) {
    INFO(pkl);
    const std::string out = in.dir / "from_pkl.npy";
    r = in.run("--template " + pkl + " --subject SubjectB", out);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(slurp(out) == want_b);  // the pickled array is the array np.save wrote
    CHECK(read_json(out + ".run.json").at("inputs").at("subject") == "SubjectB");
    CHECK(read_json(out + ".run.json").at("inputs").at("template") == pkl);
    r = in.run("--template " + pkl + " --subject SubjectA", out);
    REQUIRE(r.exit_code == 0);
    CHECK(slurp(out) == want_a);
  }
  // A pickle of one template needs no --subject.
  r = in.run("--template " + in.dir / "one.pkl", in.dir / "one.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(slurp(in.dir / "one.npy") == want_b);
}

TEST_CASE("run --template templates.pkl: a missing or unknown --subject is one line listing the subjects",
          "[cli][run][template][errors]") {
  RunInputs in;
  auto r = in.run("--template " + in.pkl2, in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(in.pkl2) && Contains("--subject") && Contains("SubjectA, SubjectB"));
  r = in.run("--template " + in.pkl2 + " --subject Nobody", in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("no template of subject 'Nobody'") && Contains("SubjectA, SubjectB"));
  r = in.run("--template " + in.a_npy + " --subject SubjectA", in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--subject") && Contains("single template"));
  CHECK_FALSE(fs::exists(in.dir / "p.npy"));
  CHECK_FALSE(fs::exists(in.dir / "p.npy.run.json"));
}

TEST_CASE("run --condition takes lipbench synth's training subjects for a model trained on them", "[cli][run][condition]") {
  RunInputs in;
  const std::string tpl = "--template " + in.a_npy;
  // tools/models/README.md: the tiny model's one-hot is splits.json's train order, SynthTalk_000001…4_TA → 0…3
  auto r = in.run(tpl + " --condition 2", in.dir / "by_index.npy");
  REQUIRE(r.exit_code == 0);
  r = in.run(tpl + " --condition SynthTalk_000003_TA", in.dir / "by_name.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(slurp(in.dir / "by_name.npy") == slurp(in.dir / "by_index.npy"));
  r = in.run(tpl + " --condition 1", in.dir / "one.npy");
  REQUIRE(r.exit_code == 0);
  CHECK(slurp(in.dir / "one.npy") != slurp(in.dir / "by_index.npy"));  // the condition matters
  const auto rec = read_json(in.dir / "by_name.npy.run.json");
  CHECK(rec.at("style") == "2");
  CHECK(rec.at("condition").at("name") == "SynthTalk_000003_TA");
  CHECK(rec.at("condition").at("index") == 2);
  CHECK_THAT(rec.at("condition").at("source").get<std::string>(), Contains("lipbench synth --preset mini"));
  CHECK_FALSE(read_json(in.dir / "by_index.npy.run.json").contains("condition"));  // unchanged for an index

  // A VOCASET subject on the 4-class model, and an unknown name: exit 2, one line saying why.
  r = in.run(tpl + " --condition FaceTalk_170725_00137_TA", in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--condition") && Contains("4 identity classes") && Contains("VOCASET"));
  r = in.run(tpl + " --condition SynthTalk_000009_TA", in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--condition") && Contains("SynthTalk_000001_TA") && Contains("0..3"));
  CHECK_FALSE(fs::exists(in.dir / "p.npy"));
}

TEST_CASE("run --condition follows the model config's train_subjects when it names them", "[cli][run][condition]") {
  RunInputs in;
  const std::string base = "run --model " + in.named + " --audio " + in.wav + " --template " + in.a_npy + " --quiet --threads 1";
  // the config written above: ["Dora", "Cleo", "Bert", "Abel"] → Bert is class 2, Abel class 3
  auto r = test::lipbench(base + " --condition 3 --out " + in.dir / "idx3.npy");
  REQUIRE(r.exit_code == 0);
  r = test::lipbench(base + " --condition Abel --out " + in.dir / "abel.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(slurp(in.dir / "abel.npy") == slurp(in.dir / "idx3.npy"));
  CHECK(read_json(in.dir / "abel.npy.run.json").at("condition").at("source") == "model config (train_subjects)");
  // The config is authoritative: a synth name is not guessed for a model that names its subjects.
  r = test::lipbench(base + " --condition SynthTalk_000003_TA --out " + in.dir / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("train_subjects: Dora, Cleo, Bert, Abel"));
}

TEST_CASE("export_imitator.py writes the yaml's train_subjects, and run --condition takes them", "[cli][run][condition][export][unsanitized]") {
  const std::string dir = test::fixture("imitator/ckpt");
  test::require_fixture(dir + "/case.json");
  test::ScratchDir tmp("run-export");
  const std::string base = std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/export_imitator.py --ckpt " +
                           dir + "/model.ckpt --wav2vec-config " + dir + "/wav2vec_config.json";
  const std::string model = tmp / "m.safetensors";
  auto r = test::run(base + " --config " + dir + "/config.yaml --out " + model);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // tools/fixtures/imitator_fixtures.py writes VOCASET's eight training subjects into the yaml;
  // 00128 is the second, class 1.
  const std::string run = "run --model " + model + " --audio " + dir + "/audio.wav --template " + dir +
                          "/template.npy --quiet --threads 1";
  r = test::lipbench(run + " --condition 1 --out " + tmp / "i1.npy");
  REQUIRE(r.exit_code == 0);
  r = test::lipbench(run + " --condition FaceTalk_170904_00128_TA --out " + tmp / "n1.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(slurp(tmp / "n1.npy") == slurp(tmp / "i1.npy"));
  CHECK(read_json(tmp / "n1.npy.run.json").at("condition").at("source") == "model config (train_subjects)");
  // A yaml whose train_subjects do not fit the checkpoint's classes: exit 2 naming the yaml.
  std::string yaml = slurp(dir + "/config.yaml");
  const size_t at = yaml.find("FaceTalk_170904_00128_TA ");
  REQUIRE(at != std::string::npos);
  yaml.erase(at, std::string("FaceTalk_170904_00128_TA ").size());
  std::ofstream(tmp / "seven.yaml") << yaml;
  r = test::run(base + " --config " + tmp / "seven.yaml" + " --out " + tmp / "bad.safetensors");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("seven.yaml") && Contains("train_subjects names 7 subjects"));
  CHECK_FALSE(fs::exists(tmp / "bad.safetensors"));
}

}  // namespace LIPBENCH_UNITY_ID
