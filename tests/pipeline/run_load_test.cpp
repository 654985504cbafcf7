// What loading returns (runner::Model::loaded(), docs/RUNNER.md "What loading returns") and the
// run record made from it (pipeline/run.hpp model_record_request, weights_record): the record reads
// no weights file again. A file replaced on disk after the load changes nothing in the record (its
// SHA-256 is that of the bytes loaded, first_token_source that of the metadata loaded); the
// record's fields equal an independent source (Python's hashlib, the safetensors header parsed by
// Python's json); the hash cache is keyed by the identity of the file loaded.
#include <catch2/catch.hpp>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/file_hash.hpp"
#include "io/npy.hpp"
#include "io/safetensors.hpp"
#include "pipeline/run.hpp"
#include "pipeline/run_provenance.hpp"
#include "runner/model.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
namespace fs = std::filesystem;

namespace {

const std::string kCodeTalker = std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/codetalker/";
const std::string kFaceFormer = std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/faceformer/";

/// The committed tiny model with `first_token` written into its config (`with_token`) or as it is
/// (its config has no first_token).
void write_tiny(const std::string& path, bool with_token) {
  const io::SafeTensors st = io::SafeTensors::open(test::kTinyModel);
  std::vector<io::TensorToWrite> w;
  for (const auto& [name, v] : st.tensors()) w.push_back({name, v.shape, v.to_float()});
  std::map<std::string, std::string> meta = st.metadata();
  nlohmann::json cfg = nlohmann::json::parse(meta.at("config"));
  REQUIRE_FALSE(cfg.contains("first_token"));
  if (with_token) cfg["first_token"] = "zeros";
  meta["config"] = cfg.dump();
  io::write_safetensors(path, w, meta);
}

/// Replaces `path` by `other`'s bytes under a new inode (written beside it, renamed over it).
void replace_file(const std::string& path, const std::string& other) {
  fs::copy_file(other, path + ".new", fs::copy_options::overwrite_existing);
  fs::rename(path + ".new", path);
}

runner::LoadOptions hashed(HashCacheOptions cache = {}) {
  runner::LoadOptions o;
  o.hash = cache;  // an empty dir: no cache, every file hashed
  return o;
}

/// first_token_source as Python reads the safetensors header (json) of `path`: "model config" when
/// the metadata's config names first_token.
std::string python_first_token_source(const test::ScratchDir& dir, const std::string& path) {
  const std::string out = dir / "source.txt";
  test::run_python_check(dir,
                         "import json, struct, sys\n"
                         "b = open(sys.argv[1], 'rb').read()\n"
                         "n = struct.unpack('<Q', b[:8])[0]\n"
                         "cfg = json.loads(json.loads(b[8:8 + n])['__metadata__']['config'])\n"
                         "open(sys.argv[2], 'w').write('model config' if 'first_token' in cfg else "
                         "'default (the model config has no first_token)')\n",
                         path + " " + out);
  return test::slurp(out);
}

}  // namespace

TEST_CASE("the run record comes from what was loaded: files replaced on disk after the load change nothing",
          "[pipeline][provenance][load]") {
  test::ScratchDir dir("run-load");
  SECTION("an Imitator model file: the SHA-256 of the bytes loaded, first_token_source of the metadata loaded") {
    const std::string model = dir / "m.safetensors", other = dir / "other.safetensors";
    write_tiny(model, /*with_token=*/true);
    write_tiny(other, /*with_token=*/false);
    const std::string want = test::hashlib_sha256(model);
    REQUIRE(want != test::hashlib_sha256(other));
    const auto size_loaded = static_cast<int64_t>(fs::file_size(model));
    std::unique_ptr<runner::Model> m = runner::load_model(model, hashed());
    const FileIdentity loaded_id = m->loaded().files.at(0).identity;
    replace_file(model, other);  // a new inode at the path, another config (no first_token), other bytes
    pipeline::RunRecordRequest q = pipeline::model_record_request(*m);
    const nlohmann::json rec = pipeline::run_record(q);
    CHECK(rec["model"]["path"] == model);
    CHECK(rec["model"]["sha256"] == want);
    CHECK(rec["model"]["first_token"] == "zeros");
    CHECK(rec["model"]["first_token_source"] == "model config");  // a read of the path would say "default (...)"
    const nlohmann::json weights = pipeline::weights_record(*m);
    REQUIRE(weights.size() == 1);
    CHECK(weights[0] == nlohmann::json({{"path", model}, {"sha256", want}}));
    CHECK(m->loaded().arch == "imitator");
    CHECK(m->loaded().dataset == "vocaset");
    CHECK(m->loaded().files[0].role == "model");
    CHECK(m->loaded().files[0].metadata.at("format") == "lipbench-imitator-v1");
    CHECK(loaded_id.size == size_loaded);
    // The identity is the loaded file's, not the replacement's (another inode).
    struct stat now {};
    REQUIRE(::stat(model.c_str(), &now) == 0);
    CHECK(loaded_id.ino != static_cast<uint64_t>(now.st_ino));
  }
  SECTION("CodeTalker: the stage-2 model and the VQ-VAE found beside it, both replaced after the load") {
    const std::string s2 = dir / "voca_stage2.pth.tar", s1 = dir / "voca_stage1.pth.tar";
    fs::copy_file(kCodeTalker + "vocaset_stage2.pth.tar", s2);
    fs::copy_file(kCodeTalker + "vocaset_stage1.pth.tar", s1);
    const std::string want2 = test::hashlib_sha256(s2), want1 = test::hashlib_sha256(s1);
    std::unique_ptr<runner::Model> m = runner::load_model(s2, hashed());
    replace_file(s2, kCodeTalker + "biwi_stage2.pth.tar");
    replace_file(s1, kCodeTalker + "biwi_stage1.pth.tar");
    const nlohmann::json rec = pipeline::run_record(pipeline::model_record_request(*m));
    CHECK(rec["model"]["sha256"] == want2);
    CHECK(rec["model"]["first_token"] == "n/a");
    const nlohmann::json weights = pipeline::weights_record(*m);
    REQUIRE(weights.size() == 2);
    CHECK(weights[0] == nlohmann::json({{"path", s2}, {"sha256", want2}}));
    CHECK(weights[1] == nlohmann::json({{"path", s1}, {"sha256", want1}}));
    CHECK(m->loaded().files[1].role == "vqvae");
    CHECK(m->loaded().files[1].metadata.empty());  // a PyTorch checkpoint has none
    CHECK(m->loaded().dataset == "vocaset");
  }
  SECTION("a model loaded without LoadOptions::hash has no SHA-256 to record") {
    std::unique_ptr<runner::Model> m = runner::load_model(kFaceFormer + "vocaset.pth");
    CHECK_FALSE(m->loaded().files.at(0).sha256.valid());
    CHECK_THROWS_AS(pipeline::weights_record(*m), std::logic_error);
  }
}

TEST_CASE("the run record's fields equal Python's hashlib and the header parsed by Python's json",
          "[pipeline][provenance][load]") {
  test::ScratchDir dir("run-load-py");
  std::vector<float> zeros(1000 * 3, 0.0f);
  io::write_npy(dir / "t1000.npy", zeros.data(), {1000, 3});
  for (bool with_token : {true, false}) {
    const std::string model = dir / (with_token ? "with.safetensors" : "without.safetensors");
    write_tiny(model, with_token);
    pipeline::RunRequest r;
    r.model = model;
    r.audio = kCodeTalker + "audio_1s.wav";
    r.templ = dir / "t1000.npy";
    r.out = dir / "p.npy";
    r.threads = 1;
    r.progress = false;
    const pipeline::RunSummary s = pipeline::run(r);
    const nlohmann::json on_disk = test::read_json(dir / "p.npy.run.json");
    CHECK(on_disk == s.record);
    CHECK(on_disk["model"]["sha256"] == test::hashlib_sha256(model));
    CHECK(on_disk["model"]["first_token_source"] == python_first_token_source(dir, model));
    CHECK(on_disk["weights"][0]["sha256"] == test::hashlib_sha256(model));
  }
  pipeline::RunRequest r;
  r.model = kCodeTalker + "vocaset_stage2.pth.tar";
  r.audio = kCodeTalker + "audio_1s.wav";
  r.templ = kCodeTalker + "template_vocaset.npy";
  r.out = dir / "ct.npy";
  r.threads = 1;
  r.progress = false;
  const nlohmann::json rec = pipeline::run(r).record;
  REQUIRE(rec["weights"].size() == 2);
  CHECK(rec["weights"][0]["sha256"] == test::hashlib_sha256(kCodeTalker + "vocaset_stage2.pth.tar"));
  CHECK(rec["weights"][1]["path"] == kCodeTalker + "vocaset_stage1.pth.tar");
  CHECK(rec["weights"][1]["sha256"] == test::hashlib_sha256(kCodeTalker + "vocaset_stage1.pth.tar"));
}

TEST_CASE("the hash of a loaded file is cached under the identity of the file loaded", "[pipeline][provenance][load]") {
  test::ScratchDir dir("run-load-cache");
  const std::string model = kFaceFormer + "vocaset.pth";  // committed: older than the 2 s racy-clean window
  const HashCacheOptions cache{dir / "cache", 0};
  std::unique_ptr<runner::Model> m = runner::load_model(model, hashed(cache));
  const runner::LoadedFile& f = m->loaded().files.at(0);
  const std::string want = test::hashlib_sha256(model);
  CHECK(f.sha256.get() == want);
  m.reset();  // the hash thread has stored the entry when it finished
  CHECK(hash_cache_lookup(cache, runner::read_tensor_table(model).identity) == want);
  // A second load answers from the cache: a wrong digest planted under the identity is what it records.
  const FileIdentity id = runner::read_tensor_table(model).identity;
  hash_cache_store(cache, id, std::string(64, 'a'));
  m = runner::load_model(model, hashed(cache));
  CHECK(m->loaded().files.at(0).sha256.get() == std::string(64, 'a'));
}

}  // namespace LIPBENCH_UNITY_ID
