// `lipbench synth --preset biwi-mini`: a small synthetic dataset in BIWI's processed layout, as
// CodeTalker and FaceFormer read it (docs/SYNTH.md, "biwi-mini"; docs/FORMATS.md, "BIWI").
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/signals.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/mesh.hpp"
#include "io/ndarray.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "preprocess/output_folder.hpp"
#include "preprocess/synth.hpp"
#include "preprocess/synth_preset.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;
namespace {
using nlohmann::ordered_json;

constexpr int64_t kBiwiVertices = 23370;

/// Short utterances: BIWI's V = 23370 makes every frame 280 kB of float32, so the preset keeps
/// its sequences under a second (docs/SYNTH.md gives the size).
const char* const kWords[] = {"Yes.", "Open.", "Move it.", "Stop.", "Good day.", "Why not?", "Maybe.", "Bob."};

struct BiwiSubject {
  std::string name;
  std::vector<int> sentences;  // e-numbers
  VoiceSettings voice;
  SpeakingStyle style;
  HeadShape shape;
};

std::string biwi_sentence_name(int n) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "e%02d", n);
  return buf;
}

}  // namespace

SynthSummary generate_synth_biwi(const SynthOptions& opt) {
  if (opt.out.empty()) throw OptionError("out", "no output folder given");
  refuse_nonempty_output(opt.out, opt.force);
  TempDir tmp{fs::path(opt.out + ".tmp-" + std::to_string(::getpid()))};
  create_temp_tree(tmp, {"vertices_npy", "wav", "regions"});

  // Two subjects of CodeTalker's training set (so train, val and test-a hold sequences) and one
  // unseen subject (test-b). Sentences: e01, e02 train; e33 val; e37 test.
  std::vector<BiwiSubject> subjects = {{"F2", {1, 2, 33, 37}, {}, {}, {}},
                                       {"M3", {1, 2, 33, 37}, {}, {}, {}},
                                       {"F1", {37}, {}, {}, {}}};
  const char* const voices[] = {"en+f2", "en+m3", "en-us+f1"};
  for (size_t i = 0; i < subjects.size(); ++i) {
    BiwiSubject& s = subjects[i];
    Rng r = Rng::derive(opt.seed, "biwi subject " + s.name);
    s.voice.voice = voices[i];
    s.voice.rate = 150 + r.below(30);
    s.voice.pitch = 35 + r.below(30);
    Rng sr = Rng::derive(opt.seed, "biwi style " + s.name);
    s.style = draw_style(sr);
    Rng hr = Rng::derive(opt.seed, "biwi shape " + s.name);
    s.shape = draw_head_shape(hr);
  }

  const HeadTopology topo = make_head_topology(kBiwiVertices);
  const int64_t V = topo.vertices;
  const double fps = io::kBiwiFps;
  SynthSummary sum;
  sum.out = opt.out;
  sum.vertices = V;
  sum.fps = fps;
  sum.subjects = static_cast<int>(subjects.size());

  using io::PyValue;
  PyValue::Dict tp;
  ordered_json seq_json = ordered_json::object();
  int64_t total = 0;
  for (const auto& s : subjects) total += static_cast<int64_t>(s.sentences.size());
  Progress prog("synth: biwi-mini", total, opt.progress && Progress::default_enabled());
  for (const auto& s : subjects) {
    const std::vector<double> tmpl = head_template(topo, s.shape);
    const FaceAnimator anim(topo, tmpl, s.style);
    io::DType f8{'<', 'f', 8};
    tp.emplace_back(PyValue(s.name),
                    PyValue(io::NdArray::from_bytes(f8, {V, 3}, false, tmpl.data(), tmpl.size() * sizeof(double), "")));
    for (int n : s.sentences) {
      check_interrupted();
      const std::string id = s.name + "_" + biwi_sentence_name(n);
      Rng wr = Rng::derive(opt.seed, "biwi text " + id);
      const std::string text = kWords[wr.below(static_cast<int>(std::size(kWords)))];
      Utterance u = synthesize_speech(text, s.voice);
      // 0.1 s of silence before and after the word.
      const size_t pad = static_cast<size_t>(std::lround(0.1 * u.sample_rate));
      std::vector<int16_t> padded(pad + u.samples.size() + pad, 0);
      std::copy(u.samples.begin(), u.samples.end(), padded.begin() + static_cast<std::ptrdiff_t>(pad));
      for (auto& p : u.phonemes) {
        p.start += 0.1;
        p.end += 0.1;
      }
      u.samples = std::move(padded);
      const double dur = static_cast<double>(u.samples.size()) / u.sample_rate;
      const int64_t T = std::max<int64_t>(1, std::llround(dur * fps));
      const MotionTrack track = coarticulate(u.phonemes, dur, T, fps, s.style, u.samples, u.sample_rate);
      std::vector<float> verts(static_cast<size_t>(T * V * 3));
      for (int64_t f = 0; f < T; ++f) anim.frame(track, f, verts.data() + f * V * 3);
      io::write_npy((tmp.path / "vertices_npy" / (id + ".npy")).string(), verts.data(), {T, V * 3});
      io::Audio a;
      a.sample_rate = u.sample_rate;
      a.samples.resize(u.samples.size());
      std::transform(u.samples.begin(), u.samples.end(), a.samples.begin(), [](int16_t x) { return float(x) / 32768.0f; });
      io::write_wav_pcm16((tmp.path / "wav" / (id + ".wav")).string(), a);
      seq_json[id] = {{"text", text}, {"frames", T}, {"samples", u.samples.size()}, {"voice", u.voice}};
      ++sum.sequences;
      sum.frames += T;
      sum.audio_seconds += dur;
      prog.tick();
    }
  }
  io::write_pickle((tmp.path / "templates.pkl").string(), PyValue(std::move(tp)));

  // regions/lve.txt (the lips) and fdd.txt (the upper face: forehead ∪ eye region), indices
  // joined by ", " as CodeTalker ships them.
  const auto regions = head_regions(topo);
  write_index_regions(tmp.path / "regions", regions);
  {
    io::Mesh mesh;  // the mean head's faces, as CodeTalker ships BIWI.ply beside the data
    const auto mean = head_template(topo, HeadShape{});
    mesh.positions.resize(mean.size());
    std::transform(mean.begin(), mean.end(), mesh.positions.begin(), [](double x) { return static_cast<float>(x); });
    mesh.faces = topo.faces;
    io::write_mesh((tmp.path / "BIWI.ply").string(), mesh);
  }
  {
    ordered_json j = synth_json_head("biwi-mini", "biwi", opt, sum);
    j["units"] = "meters";
    j["lip_pair"] = {{"upper", topo.lip_pair.upper}, {"lower", topo.lip_pair.lower}};
    j["lip_pair_note"] = "the synthetic head's lip pair; real BIWI has none known (eval skips lip_sync)";
    j["sequences"] = seq_json;
    write_file_atomic((tmp.path / "synth.json").string(), j.dump(2) + "\n");
  }
  return finish_synth_preset(tmp, opt, sum);
}

}  // namespace lipbench::preprocess
