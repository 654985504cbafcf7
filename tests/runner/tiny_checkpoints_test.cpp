// The committed small trained checkpoints of the other families (tools/models/faceformer_tiny.pth,
// tools/models/codetalker_tiny_stage{1,2}.pth.tar: trained on the synthetic mini set by
// tools/train_tiny_faceformer.py and tools/train_tiny_codetalker.py, saved in the official formats)
// read by runner::load_model as `lipbench run` reads them, on 0.3 s of a test sentence. The
// expectations are the training scripts' own PyTorch predictions of the same files (their `fixture`
// subcommands: zero template, so the offsets; condition 2), in tests/fixtures/tiny_checkpoints/.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "io/audio.hpp"
#include "io/npy.hpp"
#include "runner/model.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

TEST_CASE("the committed tiny FaceFormer and CodeTalker predict what their training scripts' PyTorch predicts", "[runner][model]") {
  const std::string src = std::string(LIPBENCH_SOURCE_DIR);
  const std::string fx = src + "/tests/fixtures/tiny_checkpoints/";
  const io::Audio audio = io::read_audio(fx + "audio.wav");
  REQUIRE(audio.sample_rate == 16000);
  REQUIRE(audio.samples.size() == 4800);
  struct Case {
    const char *file, *arch, *want;
  };
  for (const Case& c : {Case{"faceformer_tiny.pth", "faceformer", "faceformer_c2.npy"},
                        Case{"codetalker_tiny_stage2.pth.tar", "codetalker", "codetalker_c2.npy"}}) {
    INFO(c.file);
    // the CodeTalker VQ-VAE is found beside the model (codetalker_tiny_stage1.pth.tar)
    auto m = runner::load_model(src + "/tools/models/" + c.file, {});
    CHECK(m->arch() == c.arch);
    CHECK(m->dataset() == "vocaset");
    CHECK(m->vertice_dim() == 3000);
    CHECK(m->num_conditions() == 4);
    const io::NdArray want = io::read_npy(fx + c.want);
    REQUIRE(want.shape == std::vector<int64_t>{m->output_frames(audio.samples.size()), 3000});
    const std::vector<float> zero(3000, 0.0f);
    const std::vector<float> got = m->predict(audio.samples.data(), audio.samples.size(), zero.data(), 2);
    const std::vector<float> w = want.to_float();
    REQUIRE(got.size() == w.size());
    double diff = 0, spread = 0;
    for (size_t i = 0; i < got.size(); ++i) {
      diff = std::max(diff, std::abs(static_cast<double>(got[i]) - w[i]));
      spread = std::max(spread, std::abs(static_cast<double>(got[i]) - got[i % 3000]));
    }
    WARN(c.file << ", " << want.shape[0] << " frames: max |lipbench - PyTorch| = " << diff << " m");
    CHECK(diff <= 2e-7);
    CHECK(spread > 1e-4);  // the frames differ: a trained model moves the face (an untrained one would not)
  }
}

}  // namespace LIPBENCH_UNITY_ID
