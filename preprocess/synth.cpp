// `lipbench synth`: the embedded default dataset in the raw VOCASET layout (docs/SYNTH.md).
#include "preprocess/synth.hpp"
#include "core/signals.hpp"
#include "preprocess/output_folder.hpp"
#include "preprocess/mead_layout.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <future>
#include <nlohmann/json.hpp>
#include <numbers>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/fd_io.hpp"
#include "core/progress.hpp"
#include "io/mesh.hpp"
#include "io/ndarray.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "io/regions.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;


// ---- presets ----
SynthPreset synth_preset(const std::string& name) {
  auto range = [](int a, int b) {
    std::vector<int> v;
    for (int i = a; i <= b; ++i) v.push_back(i);
    return v;
  };
  SynthPreset p;
  p.name = name;
  if (name == "tiny") {
    p.vertices = 400;
    p.groups = {{"train", 2, {1, 2}}, {"val", 1, {21}}, {"test", 1, {1, 2, 21}}};
    p.split_sentences = {{"train", {1, 2}}, {"val", {21, 21}}, {"test", {21, 21}}, {"adapt", {1, 2}}};
  } else if (name == "mini") {
    p.vertices = 1000;
    // The test subject also says sentences 27 and 28, its adaptation validation sentences
    // (split adapt_val), so that all 20 adaptation sentences can be references (Table 1's 20).
    p.groups = {{"train", 4, range(1, 10)}, {"val", 1, range(21, 25)}, {"test", 1, range(1, 28)}};
    p.split_sentences = {
        {"train", {1, 10}}, {"val", {21, 25}}, {"test", {21, 26}}, {"adapt", {1, 20}}, {"adapt_val", {27, 28}}};
    p.test_amplitude = 1.45;
  } else if (name == "full") {
    p.vertices = 5023;
    p.groups = {{"train", 8, range(1, 40)}, {"val", 2, range(1, 40)}, {"test", 2, range(1, 40)}};
    p.split_sentences = {{"train", {1, 40}}, {"val", {21, 40}}, {"test", {21, 40}}, {"adapt", {1, 20}}};
  } else {
    throw OptionError("preset", "unknown preset '" + name + "' (expected mini, full, tiny, biwi-mini or mead-mini)");
  }
  return p;
}

std::string synth_subject_name(int n) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "SynthTalk_%06d_TA", n);
  return buf;
}

std::vector<std::string> synth_train_subjects(const SynthPreset& p) {
  std::vector<std::string> out;
  int n = 0;
  for (const auto& g : p.groups)
    for (int k = 0; k < g.subjects; ++k) {
      ++n;
      if (g.split == "train") out.push_back(synth_subject_name(n));
    }
  return out;
}

namespace {
using nlohmann::ordered_json;

constexpr double kFps = 60.0;
const char* const kLangs[] = {"en-us", "en", "en-gb-scotland", "en-gb-x-rp", "en-us-nyc", "en-029", "en-gb-x-gbclan", "en-gb-x-gbcwmd"};
const char* const kVariants[] = {"m1", "f2", "m3", "f1", "m2", "f3", "m4", "f4", "m5", "f5", "m6", "m7"};

struct Subject {
  std::string name, split;
  std::vector<int> sentences;
  VoiceSettings voice;
  std::string voice_used;
  SpeakingStyle style;
  HeadShape shape;
  std::vector<int> text_of;  // sentence number - 1 → index into harvard_sentences()
};

struct Seq {
  size_t subject = 0;
  int number = 0;
  std::string sentence, text;
  Utterance utt;
  int rate = 0;
  int64_t frames = 0;
  int64_t first_row = 0;
};

std::string sentence_name(int n) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "sentence%02d", n);
  return buf;
}

double round6(double x) { return std::round(x * 1e6) / 1e6; }

io::NdArray make_array(char kind, int itemsize, std::vector<int64_t> shape, const void* data, size_t nbytes) {
  io::DType dt;
  dt.byteorder = itemsize == 1 ? '|' : '<';
  dt.kind = kind;
  dt.itemsize = itemsize;
  return io::NdArray::from_bytes(dt, std::move(shape), false, data, nbytes, "");
}

ordered_json style_json(const SpeakingStyle& s) {
  return ordered_json{{"amplitude", round6(s.amplitude)},
                      {"rounding", round6(s.rounding)},
                      {"asymmetry", round6(s.asymmetry)},
                      {"smile", round6(s.smile)},
                      {"anticipation_s", round6(s.anticipation)},
                      {"carryover", round6(s.carryover)},
                      {"brow", round6(s.brow)},
                      {"jaw_shift_m_per_rad", round6(s.jaw_shift)},
                      {"idiosyncratic",
                       {{"lip", s.idio_lip < 0 ? "lower" : "upper"},
                        {"centre", round6(s.idio_s)},
                        {"width", round6(s.idio_width)},
                        {"direction", {round6(s.idio_dir[0]), round6(s.idio_dir[1]), round6(s.idio_dir[2])}},
                        {"amplitude_m", round6(s.idio_amp)}}}};
}

ordered_json shape_json(const HeadShape& h) {
  return ordered_json{{"scale_x", round6(h.scale_x)}, {"scale_y", round6(h.scale_y)}, {"scale_z", round6(h.scale_z)},
                      {"nose", round6(h.nose)},       {"lips", round6(h.lips)},       {"chin", round6(h.chin)},
                      {"eyes", round6(h.eyes)},       {"mouth_width", round6(h.mouth_width)},
                      {"jaw_width", round6(h.jaw_width)}, {"lip_gap_m", round6(h.lip_gap)}};
}

/// Speech for one sentence: 2–5 s including the silences around it (the rate is adjusted).
Utterance speak(const std::string& text, VoiceSettings v, double lead, double trail, int& rate_used) {
  Utterance u;
  for (int attempt = 0; attempt < 8; ++attempt) {
    u = synthesize_speech(text, v);
    const double d = static_cast<double>(u.samples.size()) / u.sample_rate + lead + trail;
    if (d < 2.0 && v.rate > 90) v.rate = std::max(90, static_cast<int>(v.rate * 0.85));
    else if (d > 5.0 && v.rate < 300) v.rate = std::min(300, static_cast<int>(v.rate * 1.15) + 1);
    else break;
  }
  rate_used = v.rate;
  const size_t a = static_cast<size_t>(std::lround(lead * u.sample_rate));
  const size_t b = static_cast<size_t>(std::lround(trail * u.sample_rate));
  std::vector<int16_t> padded(a + u.samples.size() + b, 0);
  std::copy(u.samples.begin(), u.samples.end(), padded.begin() + static_cast<std::ptrdiff_t>(a));
  u.samples = std::move(padded);
  const double shift = static_cast<double>(a) / u.sample_rate;
  for (auto& p : u.phonemes) {
    p.start = round6(p.start + shift);
    p.end = round6(p.end + shift);
  }
  return u;
}

}  // namespace

SynthSummary generate_synth(const SynthOptions& opt) {
  if (opt.preset == "biwi-mini") return generate_synth_biwi(opt);  // BIWI's processed layout (synth_biwi.cpp)
  if (opt.preset == "mead-mini") return generate_synth_mead(opt);  // ProbTalk3D's 3D MEAD layout (mead_layout.cpp)
  const SynthPreset preset = synth_preset(opt.preset);
  if (opt.out.empty()) throw OptionError("out", "no output folder given");
  refuse_nonempty_output(opt.out, opt.force);
  TempDir tmp{fs::path(opt.out + ".tmp-" + std::to_string(::getpid()))};
  create_temp_tree(tmp, {});
  auto file = [&](const char* name) { return (tmp.path / name).string(); };

  const auto& texts = harvard_sentences();
  // ---- subjects ----
  std::vector<Subject> subjects;
  {
    Rng vr = Rng::derive(opt.seed, "voices");
    const int lang_off = vr.below(8);
    std::vector<int> var(12);
    for (int i = 0; i < 12; ++i) var[static_cast<size_t>(i)] = i;
    for (int i = 11; i > 0; --i) std::swap(var[static_cast<size_t>(i)], var[static_cast<size_t>(vr.below(i + 1))]);
    int n = 0;
    for (const auto& g : preset.groups) {
      for (int k = 0; k < g.subjects; ++k, ++n) {
        Subject s;
        s.name = synth_subject_name(n + 1);
        s.split = g.split;
        s.sentences = g.sentences;
        Rng r = Rng::derive(opt.seed, "subject " + s.name);
        s.voice.voice = std::string(kLangs[(n + lang_off) % 8]) + "+" + kVariants[var[static_cast<size_t>(n % 12)]];
        s.voice.rate = 135 + r.below(36);
        s.voice.pitch = 30 + r.below(41);
        s.voice.range = 30 + r.below(41);
        Rng sr = Rng::derive(opt.seed, "style " + s.name);
        s.style = draw_style(sr);
        if (preset.test_amplitude > 0 && s.split == "test") s.style.amplitude = preset.test_amplitude;
        Rng hr = Rng::derive(opt.seed, "shape " + s.name);
        s.shape = draw_head_shape(hr);
        Rng tr = Rng::derive(opt.seed, "sentences " + s.name);
        s.text_of.resize(texts.size());
        for (size_t i = 0; i < texts.size(); ++i) s.text_of[i] = static_cast<int>(i);
        for (size_t i = texts.size() - 1; i > 0; --i)
          std::swap(s.text_of[i], s.text_of[static_cast<size_t>(tr.below(static_cast<int>(i) + 1))]);
        subjects.push_back(std::move(s));
      }
    }
  }

  // ---- speech (espeak-ng has global state: one thread, in a fixed order) ----
  std::vector<Seq> seqs;
  for (size_t si = 0; si < subjects.size(); ++si)
    for (int n : subjects[si].sentences) {
      Seq q;
      q.subject = si;
      q.number = n;
      q.sentence = sentence_name(n);
      q.text = texts[static_cast<size_t>(subjects[si].text_of[static_cast<size_t>(n - 1)])];
      seqs.push_back(std::move(q));
    }
  {
    Progress prog("synth: speech", static_cast<int64_t>(seqs.size()), opt.progress && Progress::default_enabled());
    for (auto& q : seqs) {
      check_interrupted();
      Subject& s = subjects[q.subject];
      Rng r = Rng::derive(opt.seed, "pad " + s.name + " " + q.sentence);
      const double lead = 0.20 + 0.15 * r.uniform();
      q.utt = speak(q.text, s.voice, lead, 0.30, q.rate);
      s.voice_used = q.utt.voice;
      const double dur = static_cast<double>(q.utt.samples.size()) / q.utt.sample_rate;
      q.frames = std::max<int64_t>(1, std::llround(dur * kFps));
      prog.tick();
    }
  }
  int64_t N = 0;
  for (auto& q : seqs) {
    q.first_row = N;
    N += q.frames;
  }

  // ---- faces ----
  const HeadTopology topo = make_head_topology(preset.vertices);
  const int64_t V = topo.vertices;
  std::vector<std::vector<double>> templates;
  std::vector<FaceAnimator> animators;
  for (const auto& s : subjects) {
    templates.push_back(head_template(topo, s.shape));
    animators.emplace_back(topo, templates.back(), s.style);
  }

  const int threads = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
  {
    AtomicFile verts_file(file("data_verts.npy"));
    const std::string& vpath = verts_file.temp_path();
    const int fd = ::open(vpath.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) throw IOError(file("data_verts.npy"), std::string("cannot create: ") + std::strerror(errno));
    struct Closer {
      int fd;
      ~Closer() {
        if (fd >= 0) ::close(fd);
      }
    } closer{fd};
    const std::string header = io::npy_header(io::DType{'<', 'f', 4}, {N, V, 3});
    write_all(fd, header.data(), header.size(), file("data_verts.npy"));

    Progress prog("synth: faces", N, opt.progress && Progress::default_enabled());
    std::vector<float> buf[2];
    std::future<void> pending;
    for (size_t k = 0; k < seqs.size(); ++k) {
      check_interrupted();
      const Seq& q = seqs[k];
      const Subject& s = subjects[q.subject];
      const MotionTrack track = coarticulate(q.utt.phonemes, static_cast<double>(q.utt.samples.size()) / q.utt.sample_rate,
                                             q.frames, kFps, s.style, q.utt.samples, q.utt.sample_rate);
      std::vector<float>& b = buf[k % 2];
      b.resize(static_cast<size_t>(q.frames * V * 3));
      const FaceAnimator& anim = animators[q.subject];
      const int nt = static_cast<int>(std::min<int64_t>(threads, q.frames));
      auto work = [&](int tid) {
        for (int64_t f = tid; f < q.frames; f += nt) anim.frame(track, f, b.data() + f * V * 3);
      };
      if (nt <= 1) {
        work(0);
      } else {
        std::vector<std::thread> pool;
        for (int t = 1; t < nt; ++t) pool.emplace_back(work, t);
        work(0);
        for (auto& th : pool) th.join();
      }
      if (pending.valid()) pending.get();
      pending = std::async(std::launch::async, [fd, &b, path = file("data_verts.npy")] {
        write_all(fd, b.data(), b.size() * sizeof(float), path);
      });
      prog.tick(q.frames);
    }
    if (pending.valid()) pending.get();
    if (::close(fd) != 0) {
      closer.fd = -1;
      throw IOError(file("data_verts.npy"), std::string("cannot write: ") + std::strerror(errno));
    }
    closer.fd = -1;
    verts_file.commit();
  }
  check_interrupted();

  // ---- the pickles ----
  using io::PyValue;
  {
    PyValue::Dict idx;
    for (size_t si = 0; si < subjects.size(); ++si) {
      PyValue::Dict per_sentence;
      for (const auto& q : seqs) {
        if (q.subject != si) continue;
        PyValue::Dict frames;
        frames.reserve(static_cast<size_t>(q.frames));
        for (int64_t f = 0; f < q.frames; ++f) frames.emplace_back(PyValue(f), PyValue(q.first_row + f));
        per_sentence.emplace_back(PyValue(q.sentence), PyValue(std::move(frames)));
      }
      idx.emplace_back(PyValue(subjects[si].name), PyValue(std::move(per_sentence)));
    }
    io::write_pickle(file("subj_seq_to_idx.pkl"), PyValue(std::move(idx)));
  }
  {
    PyValue::Dict audio;
    for (size_t si = 0; si < subjects.size(); ++si) {
      PyValue::Dict per_sentence;
      for (const auto& q : seqs) {
        if (q.subject != si) continue;
        PyValue::Dict entry;
        entry.emplace_back(PyValue(std::string("audio")),
                           PyValue(make_array('i', 2, {static_cast<int64_t>(q.utt.samples.size())}, q.utt.samples.data(),
                                              q.utt.samples.size() * sizeof(int16_t))));
        entry.emplace_back(PyValue(std::string("sample_rate")), PyValue(static_cast<int64_t>(q.utt.sample_rate)));
        per_sentence.emplace_back(PyValue(q.sentence), PyValue(std::move(entry)));
      }
      audio.emplace_back(PyValue(subjects[si].name), PyValue(std::move(per_sentence)));
    }
    io::write_pickle(file("raw_audio_fixed.pkl"), PyValue(std::move(audio)));
  }
  {
    PyValue::Dict tp;
    for (size_t si = 0; si < subjects.size(); ++si)
      tp.emplace_back(PyValue(subjects[si].name), PyValue(make_array('f', 8, {V, 3}, templates[si].data(),
                                                                     templates[si].size() * sizeof(double))));
    io::write_pickle(file("templates.pkl"), PyValue(std::move(tp)));
  }
  const auto regions = head_regions(topo);
  {
    PyValue::Dict masks;
    for (const auto& [name, r] : regions) {
      std::vector<int64_t> ids(r.indices.begin(), r.indices.end());
      masks.emplace_back(PyValue(name), PyValue(make_array('i', 8, {static_cast<int64_t>(ids.size())}, ids.data(),
                                                           ids.size() * sizeof(int64_t))));
    }
    io::write_pickle(file("masks.pkl"), PyValue(std::move(masks)));
    io::RegionSet rs;
    rs.regions = regions;
    rs.lip_pair = topo.lip_pair;
    rs.source = file("regions.json");
    io::write_regions_json(file("regions.json"), rs);
  }
  {
    io::Mesh mesh;
    const auto mean = head_template(topo, HeadShape{});
    mesh.positions.assign(mean.begin(), mean.end());
    std::transform(mean.begin(), mean.end(), mesh.positions.begin(), [](double x) { return static_cast<float>(x); });
    mesh.faces = topo.faces;
    io::write_mesh(file("template.ply"), mesh);
  }
  // ---- JSON side files ----
  {
    ordered_json splits = ordered_json::object();
    for (const char* split : {"train", "val", "test", "adapt", "adapt_val"}) {
      if (!preset.split_sentences.count(split)) continue;
      const std::string sp = split;
      const std::string want = sp == "adapt" || sp == "adapt_val" ? "test" : sp;
      ordered_json names = ordered_json::array();
      for (const auto& s : subjects)
        if (s.split == want) names.push_back(s.name);
      const auto& r = preset.split_sentences.at(split);
      splits[split] = {{"subjects", names}, {"sentences", {r[0], r[1]}}};
    }
    write_file_atomic(file("splits.json"), splits.dump(2) + "\n");
  }
  {
    ordered_json j;
    j["fps"] = kFps;
    j["sample_rate"] = seqs.empty() ? 22050 : seqs.front().utt.sample_rate;
    ordered_json sq = ordered_json::object();
    for (const auto& q : seqs) {
      const Subject& s = subjects[q.subject];
      ordered_json ph = ordered_json::array();
      for (const auto& p : q.utt.phonemes) ph.push_back({{"phoneme", p.phoneme}, {"start", p.start}, {"end", p.end}});
      sq[s.name + "_" + q.sentence] = {{"subject", s.name},
                                       {"sentence", q.sentence},
                                       {"text", q.text},
                                       {"voice", q.utt.voice},
                                       {"rate", q.rate},
                                       {"frames", q.frames},
                                       {"samples", q.utt.samples.size()},
                                       {"first_row", q.first_row},
                                       {"phonemes", ph}};
    }
    j["sequences"] = sq;
    write_file_atomic(file("phonemes.json"), j.dump(1) + "\n");
  }
  {
    ordered_json j;
    j["generator"] = "lipbench synth";
    j["format_version"] = 1;
    j["preset"] = preset.name;
    j["seed"] = opt.seed;
    j["fps"] = kFps;
    j["sample_rate"] = seqs.empty() ? 22050 : seqs.front().utt.sample_rate;
    j["vertices"] = V;
    j["faces"] = topo.faces.size();
    j["rows"] = N;
    j["lip_pair"] = {{"upper", topo.lip_pair.upper}, {"lower", topo.lip_pair.lower}};
    j["units"] = "meters";
    ordered_json subj = ordered_json::object();
    for (const auto& s : subjects)
      subj[s.name] = {{"split", s.split},
                      {"voice", s.voice.voice},
                      {"voice_used", s.voice_used},
                      {"rate", s.voice.rate},
                      {"pitch", s.voice.pitch},
                      {"range", s.voice.range},
                      {"style", style_json(s.style)},
                      {"shape", shape_json(s.shape)}};
    j["subjects"] = subj;
    write_file_atomic(file("synth.json"), j.dump(2) + "\n");
  }
  check_interrupted();

  SynthSummary sum;
  sum.out = opt.out;
  sum.subjects = static_cast<int>(subjects.size());
  sum.sequences = static_cast<int>(seqs.size());
  sum.frames = N;
  sum.vertices = V;
  for (const auto& q : seqs) sum.audio_seconds += static_cast<double>(q.utt.samples.size()) / q.utt.sample_rate;
  for (const auto& e : fs::directory_iterator(tmp.path)) sum.bytes += e.file_size();

  // ---- move the folder into place ----
  move_folder_into_place(tmp, opt.out, opt.force);
  return sum;
}

}  // namespace lipbench::preprocess
