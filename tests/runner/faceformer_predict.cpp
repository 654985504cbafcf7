// A test and bench program (not installed, not part of the CLI): one FaceFormer prediction from a
// PyTorch checkpoint, the whole process as `lipbench run` will do it once the CLI dispatches to the
// FaceFormer family (bench/faceformer_bench.sh times it against the official predict()).
//   faceformer_predict MODEL.pth AUDIO.wav TEMPLATE.npy CONDITION OUT.npy [THREADS] [DATASET]
// AUDIO must be 16 kHz mono; TEMPLATE holds vertice_dim floats. Errors: one line, exit 2.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/npy.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/faceformer.hpp"
#include "runner/imitator.hpp"  // set_runner_threads

using namespace lipbench;

int main(int argc, char** argv) {
  if (argc < 6 || argc > 8) {
    std::fprintf(stderr, "usage: faceformer_predict MODEL.pth AUDIO.wav TEMPLATE.npy CONDITION OUT.npy [THREADS] [DATASET]\n");
    return 2;
  }
  try {
    if (argc > 6) runner::set_runner_threads(std::stoi(argv[6]));
    io::TorchCheckpoint ck = io::TorchCheckpoint::open(argv[1]);
    runner::TensorTable t;
    t.tensors = ck.tensors();
    t.owner = ck.owner();
    t.path = argv[1];
    runner::LoadOptions o;
    if (argc > 7) o.dataset = argv[7];
    auto m = runner::load_faceformer(t, o);
    io::Audio a = io::read_audio(argv[2]);
    if (a.sample_rate != 16000) throw InputError(argv[2], "audio must be 16 kHz (this program does not resample)");
    std::vector<float> tmpl = io::read_npy(argv[3]).to_float();
    if (tmpl.size() != static_cast<size_t>(m->vertice_dim()))
      throw InputError(argv[3], "template has " + std::to_string(tmpl.size()) + " values, the model " +
                                    std::to_string(m->vertice_dim()));
    std::vector<float> v = m->predict(a.samples.data(), a.samples.size(), tmpl.data(), std::stoi(argv[4]));
    const int64_t T = static_cast<int64_t>(v.size() / tmpl.size());
    io::write_npy(argv[5], v.data(), {T, static_cast<int64_t>(m->vertice_dim())});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "faceformer_predict: %s\n", e.what());
    return 2;
  }
  return 0;
}
