// 3D MEAD's parameters → vertices (ProbTalk3D's param_to_vert.py), and `synth --preset mead-mini`
// (docs/SYNTH.md "mead-mini"; docs/FORMATS.md "3D MEAD").
#include "preprocess/mead_layout.hpp"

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
#include "io/mead_layout.hpp"
#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/regions.hpp"
#include "preprocess/flame.hpp"
#include "preprocess/output_folder.hpp"
#include "preprocess/synth_preset.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;

FlameParams mead_flame_params(const float* p, int64_t T, const MeadConversion& c) {
  FlameParams f(T);
  f.shape_count = c.shape;
  f.expression_count = c.expression;
  f.shape.resize(static_cast<size_t>(T * c.shape));
  f.expression.resize(static_cast<size_t>(T * c.expression));
  f.jaw_pose.resize(static_cast<size_t>(T * 3));
  for (int64_t t = 0; t < T; ++t) {
    const float* row = p + t * io::kMeadWidth;
    std::copy_n(row, c.shape, f.shape.data() + t * c.shape);
    std::copy_n(row + 300, c.expression, f.expression.data() + t * c.expression);
    std::copy_n(row + 400, 3, f.jaw_pose.data() + t * 3);
  }
  return f;
}

VertexArray mead_vertices(const io::FlameModel& m, const std::string& file, const MeadConversion& c, int threads) {
  const io::NdArray a = io::read_npy(file);
  const auto& s = a.shape;
  if (!((s.size() == 3 && s[0] == 1 && s[2] == io::kMeadWidth) || (s.size() == 2 && s[1] == io::kMeadWidth)))
    throw FormatError(file, "has shape " + io::format_shape(s) + "; the 3D MEAD layout stores (1, T, 403) or (T, 403)");
  const int64_t T = s[s.size() - 2];
  const std::vector<float> p = a.to_float();
  for (int64_t t = 0; t < T; ++t)
    for (int64_t k = 0; k < io::kMeadWidth; ++k) {
      const float x = p[static_cast<size_t>(t * io::kMeadWidth + k)];
      if (!std::isfinite(x)) {
        const char* block = k < 300 ? "shape" : k < 400 ? "expression" : "jaw";
        throw FormatError(file, "frame " + std::to_string(t) + ": parameter " + std::to_string(k) + " (" + block + ") is " +
                                    (std::isnan(x) ? "NaN" : "Inf"));
      }
    }
  std::vector<float> v = flame_vertices(m, mead_flame_params(p.data(), T, c), threads);
  return VertexArray::from_vector(std::move(v), T, m.vertices);
}

// ---------------------------------------------------------------------------------------------
// The synthetic FLAME model
// ---------------------------------------------------------------------------------------------
namespace {

constexpr int64_t kSynthFlameVertices = 5023;
constexpr int64_t kSynthShapeDirs = 400;  // 300 shape + 100 expression
constexpr int64_t kSynthJoints = 5;

/// A smooth field over the head: Gaussian bumps (in metres, σ = `width`) at `bumps` random
/// vertices, each with a random 3-D amplitude of scale `scale`, added into `dir` (V × 3).
void add_synth_bumps(const std::vector<float>& X, Rng& r, int bumps, double width, double scale, const std::vector<int32_t>* within,
               float* dir) {
  const int64_t V = static_cast<int64_t>(X.size() / 3);
  for (int b = 0; b < bumps; ++b) {
    const int32_t c = within && !within->empty() ? (*within)[static_cast<size_t>(r.below(static_cast<int>(within->size())))]
                                                 : static_cast<int32_t>(r.below(static_cast<int>(V)));
    const double amp[3] = {scale * r.normal(), scale * r.normal(), scale * r.normal()};
    const double cx = X[static_cast<size_t>(3 * c)], cy = X[static_cast<size_t>(3 * c + 1)], cz = X[static_cast<size_t>(3 * c + 2)];
    for (int64_t v = 0; v < V; ++v) {
      const double dx = X[static_cast<size_t>(3 * v)] - cx, dy = X[static_cast<size_t>(3 * v + 1)] - cy,
                   dz = X[static_cast<size_t>(3 * v + 2)] - cz;
      const double d2 = (dx * dx + dy * dy + dz * dz) / (width * width);
      if (d2 > 25) continue;
      const double g = std::exp(-0.5 * d2);
      for (int k = 0; k < 3; ++k) dir[3 * v + k] += static_cast<float>(amp[k] * g);
    }
  }
}

}  // namespace

io::FlameModel synthetic_flame_model(uint64_t seed) {
  const HeadTopology topo = make_head_topology(kSynthFlameVertices);
  const int64_t V = topo.vertices;
  const std::vector<double> tmpl = head_template(topo, HeadShape{});
  const auto regions = head_regions(topo);
  io::FlameModel m;
  m.source = "synthetic FLAME model";
  m.vertices = V;
  m.shape_dirs = kSynthShapeDirs;
  m.joints = kSynthJoints;
  m.pose_dirs = 9 * (kSynthJoints - 1);
  m.v_template.assign(tmpl.begin(), tmpl.end());
  m.faces = topo.faces;
  m.j_regressor_storage = "dense";
  const auto& lips = regions.at("lips").indices;
  // Shape: broad bumps over the whole head (≈ 2 mm per unit coefficient, decaying with the index,
  // as FLAME's PCA variances do); expression: narrower bumps on the lips and the face.
  m.shapedirs.assign(static_cast<size_t>(kSynthShapeDirs * V * 3), 0.0f);
  Rng r = Rng::derive(seed, "mead-mini flame shapedirs");
  const auto& face = regions.at("face").indices;
  for (int64_t k = 0; k < kSynthShapeDirs; ++k) {
    float* dir = m.shapedirs.data() + k * V * 3;
    if (k < 300) add_synth_bumps(m.v_template, r, 2, 0.05, 0.002 / std::sqrt(1.0 + static_cast<double>(k)), nullptr, dir);
    else add_synth_bumps(m.v_template, r, 2, 0.015, 0.003 / std::sqrt(1.0 + static_cast<double>(k - 300)), k < 320 ? &lips : &face, dir);
  }
  m.posedirs.assign(static_cast<size_t>(m.pose_dirs * V * 3), 0.0f);
  Rng pr = Rng::derive(seed, "mead-mini flame posedirs");
  for (int64_t k = 0; k < m.pose_dirs; ++k) add_synth_bumps(m.v_template, pr, 1, 0.03, 0.001, &face, m.posedirs.data() + k * V * 3);
  // Joints (J_regressor rows, uniform over a vertex set): the root and the neck at the centroid
  // of the lower head, the jaw behind the mouth, the eyes at their regions' centroids.
  double ymin = 1e9, ymax = -1e9, mouth_y = 0;
  for (int64_t v = 0; v < V; ++v) {
    ymin = std::min(ymin, tmpl[static_cast<size_t>(3 * v + 1)]);
    ymax = std::max(ymax, tmpl[static_cast<size_t>(3 * v + 1)]);
  }
  for (int32_t v : lips) mouth_y += tmpl[static_cast<size_t>(3 * v + 1)] / static_cast<double>(lips.size());
  std::vector<std::vector<int32_t>> sets(kSynthJoints);
  for (int64_t v = 0; v < V; ++v)
    if (tmpl[static_cast<size_t>(3 * v + 1)] < ymin + 0.3 * (ymax - ymin)) sets[0].push_back(static_cast<int32_t>(v));
  sets[1] = sets[0];
  for (int64_t v = 0; v < V; ++v)
    if (std::abs(tmpl[static_cast<size_t>(3 * v + 1)] - mouth_y) < 0.1 * (ymax - ymin)) sets[2].push_back(static_cast<int32_t>(v));
  sets[3] = regions.at("left_eye_region").indices;
  sets[4] = regions.at("right_eye_region").indices;
  m.j_regressor.assign(static_cast<size_t>(kSynthJoints * V), 0.0f);
  for (int64_t j = 0; j < kSynthJoints; ++j)
    for (int32_t v : sets[static_cast<size_t>(j)])
      m.j_regressor[static_cast<size_t>(j * V + v)] = 1.0f / static_cast<float>(sets[static_cast<size_t>(j)].size());
  m.j_regressor_nonzeros = 0;
  for (float w : m.j_regressor) m.j_regressor_nonzeros += w != 0;
  // Skinning: the jaw moves the vertices below the mouth line (a smooth ramp), the neck the
  // lower head, the eyes their regions, the root the rest.
  m.weights.assign(static_cast<size_t>(V * kSynthJoints), 0.0f);
  std::vector<int8_t> eye(static_cast<size_t>(V), 0);
  for (int32_t v : sets[3]) eye[static_cast<size_t>(v)] = 3;
  for (int32_t v : sets[4]) eye[static_cast<size_t>(v)] = 4;
  const double h = ymax - ymin;
  for (int64_t v = 0; v < V; ++v) {
    const double y = tmpl[static_cast<size_t>(3 * v + 1)];
    const double z = tmpl[static_cast<size_t>(3 * v + 2)];
    double w[kSynthJoints] = {0, 0, 0, 0, 0};
    const double below = std::clamp((mouth_y - y) / (0.08 * h) + 0.5, 0.0, 1.0);
    w[2] = z > 0 ? below * 0.9 : 0.0;  // the front of the face only
    w[1] = std::clamp((ymin + 0.25 * h - y) / (0.1 * h), 0.0, 1.0) * (1 - w[2]) * 0.5;
    if (eye[static_cast<size_t>(v)]) w[eye[static_cast<size_t>(v)]] = 0.2;
    w[0] = 1 - w[1] - w[2] - w[3] - w[4];
    for (int64_t j = 0; j < kSynthJoints; ++j) m.weights[static_cast<size_t>(v * kSynthJoints + j)] = static_cast<float>(w[j]);
  }
  m.parents = {-1, 0, 1, 1, 1};
  return m;
}

void write_flame_npz(const io::FlameModel& m, const std::string& path) {
  const int64_t V = m.vertices, K = m.shape_dirs, P = m.pose_dirs, J = m.joints;
  auto f8 = [](const std::vector<float>& a) { return std::vector<double>(a.begin(), a.end()); };
  // The file stores shapedirs and posedirs V × 3 × K (the model holds them direction-major).
  auto vertex_major = [&](const std::vector<float>& dirs, int64_t n) {
    std::vector<double> out(static_cast<size_t>(V * 3 * n));
    for (int64_t k = 0; k < n; ++k)
      for (int64_t r = 0; r < V * 3; ++r) out[static_cast<size_t>(r * n + k)] = dirs[static_cast<size_t>(k * V * 3 + r)];
    return out;
  };
  std::vector<uint32_t> faces;
  for (const auto& f : m.faces) faces.insert(faces.end(), {static_cast<uint32_t>(f[0]), static_cast<uint32_t>(f[1]), static_cast<uint32_t>(f[2])});
  std::vector<int64_t> tree(static_cast<size_t>(2 * J));
  for (int64_t j = 0; j < J; ++j) {
    tree[static_cast<size_t>(j)] = j == 0 ? int64_t{4294967295} : m.parents[static_cast<size_t>(j)];  // FLAME 2020 stores 2**32 - 1
    tree[static_cast<size_t>(J + j)] = j;
  }
  const io::DType d8{'<', 'f', 8}, u4{'<', 'u', 4}, i8{'<', 'i', 8};
  const auto vt = f8(m.v_template), sd = vertex_major(m.shapedirs, K), pd = vertex_major(m.posedirs, P), jr = f8(m.j_regressor),
             w = f8(m.weights);
  io::write_npz(path, {{"f", io::npy_bytes(u4, {static_cast<int64_t>(m.faces.size()), 3}, faces.data())},
                       {"v_template", io::npy_bytes(d8, {V, 3}, vt.data())},
                       {"shapedirs", io::npy_bytes(d8, {V, 3, K}, sd.data())},
                       {"posedirs", io::npy_bytes(d8, {V, 3, P}, pd.data())},
                       {"J_regressor", io::npy_bytes(d8, {J, V}, jr.data())},
                       {"kintree_table", io::npy_bytes(i8, {2, J}, tree.data())},
                       {"weights", io::npy_bytes(d8, {V, J}, w.data())}});
}

// ---------------------------------------------------------------------------------------------
// mead-mini
// ---------------------------------------------------------------------------------------------
namespace {

const char* const kMeadWords[] = {"Yes.", "Open it.", "Move on.", "Stop there.", "Good day.", "Why not?", "Maybe.", "Come back."};

struct MeadSubject {
  std::string name;
  std::vector<std::array<int, 3>> sequences;  // sentence, emotion, intensity
  VoiceSettings voice;
};

std::string mead_stem(const std::string& subject, int sentence, int emotion, int intensity) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%03d_%d_%d", subject.c_str(), sentence, emotion, intensity);
  return buf;
}

}  // namespace

SynthSummary generate_synth_mead(const SynthOptions& opt) {
  if (opt.out.empty()) throw OptionError("out", "no output folder given");
  refuse_nonempty_output(opt.out, opt.force);
  TempDir tmp{fs::path(opt.out + ".tmp-" + std::to_string(::getpid()))};
  create_temp_tree(tmp, {"param", "wav", "regions"});

  // Two subjects of ProbTalk3D's "pred" list (test split: neutral 037, emotional 028) and one of
  // its "rest" list; happy, sad and angry at the three levels.
  std::vector<MeadSubject> subjects = {{"M003", {}, {}}, {"W009", {}, {}}, {"M032", {{37, 0, 0}}, {}}};
  for (size_t i = 0; i < 2; ++i) {
    subjects[i].sequences.push_back({37, 0, 0});
    for (int e : {1, 2, 6})
      for (int l = 0; l < 3; ++l) subjects[i].sequences.push_back({28, e, l});
  }
  const char* const voices[] = {"en+m3", "en+f2", "en+m1"};
  for (size_t i = 0; i < subjects.size(); ++i) {
    Rng r = Rng::derive(opt.seed, "mead subject " + subjects[i].name);
    subjects[i].voice.voice = voices[i];
    subjects[i].voice.rate = 160 + r.below(30);
    subjects[i].voice.pitch = 35 + r.below(30);
  }
  const io::FlameModel model = synthetic_flame_model(opt.seed);
  write_flame_npz(model, (tmp.path / "generic_model.npz").string());
  const double fps = io::kMeadFps;
  SynthSummary sum;
  sum.out = opt.out;
  sum.vertices = model.vertices;
  sum.fps = fps;
  sum.subjects = static_cast<int>(subjects.size());
  nlohmann::ordered_json seq_json = nlohmann::ordered_json::object();
  int64_t total = 0;
  for (const auto& s : subjects) total += static_cast<int64_t>(s.sequences.size());
  Progress prog("synth: mead-mini", total, opt.progress && Progress::default_enabled());
  // Emotions as fixed expression offsets (scaled by the level), the same for every subject.
  std::vector<std::vector<float>> emotion_offset(io::mead_emotions().size(), std::vector<float>(100, 0.0f));
  for (size_t e = 1; e < emotion_offset.size(); ++e) {
    Rng er = Rng::derive(opt.seed, "mead emotion " + io::mead_emotions()[e]);
    for (int k = 0; k < 100; ++k) emotion_offset[e][static_cast<size_t>(k)] = static_cast<float>(er.normal() * (k < 20 ? 0.8 : 0.2));
  }
  for (const auto& s : subjects) {
    Rng shr = Rng::derive(opt.seed, "mead shape " + s.name);
    std::vector<float> shape(300);
    for (int k = 0; k < 300; ++k) shape[static_cast<size_t>(k)] = static_cast<float>(shr.normal() * (k < 50 ? 1.0 : 0.1));
    for (const auto& [sentence, emotion, intensity] : s.sequences) {
      check_interrupted();
      const std::string id = mead_stem(s.name, sentence, emotion, intensity);
      Rng wr = Rng::derive(opt.seed, "mead text " + id);
      const std::string text = kMeadWords[wr.below(static_cast<int>(std::size(kMeadWords)))];
      Utterance u = synthesize_speech(text, s.voice);
      const double dur = static_cast<double>(u.samples.size()) / u.sample_rate;
      const int64_t T = std::max<int64_t>(2, std::llround(dur * fps));
      // Per frame: the subject's shape (EMICA estimates it per frame: a little jitter), the
      // emotion's offset × level, a speech-driven mouth (the audio's RMS envelope) on the first
      // expression coefficients and the jaw's opening rotation.
      const double level = emotion == 0 ? 0.0 : 0.4 * (intensity + 1);
      std::vector<float> p(static_cast<size_t>(T * io::kMeadWidth));
      Rng jr = Rng::derive(opt.seed, "mead jitter " + id);
      const size_t hop = static_cast<size_t>(u.sample_rate / fps);
      for (int64_t t = 0; t < T; ++t) {
        double e2 = 0;
        size_t n = 0;
        for (size_t i = static_cast<size_t>(t) * hop; i < std::min(u.samples.size(), static_cast<size_t>(t + 1) * hop); ++i, ++n)
          e2 += (u.samples[i] / 32768.0) * (u.samples[i] / 32768.0);
        const double rms = n ? std::sqrt(e2 / static_cast<double>(n)) : 0.0;
        const double open = std::min(1.0, rms * 6.0);
        float* row = p.data() + t * io::kMeadWidth;
        for (int k = 0; k < 300; ++k) row[k] = shape[static_cast<size_t>(k)] + static_cast<float>(0.01 * jr.normal());
        for (int k = 0; k < 100; ++k) row[300 + k] = static_cast<float>(level * emotion_offset[static_cast<size_t>(emotion)][static_cast<size_t>(k)]);
        row[300] += static_cast<float>(2.0 * open);
        row[301] += static_cast<float>(0.8 * open * std::sin(0.7 * static_cast<double>(t)));
        row[400] = static_cast<float>(0.02 + 0.18 * open);  // jaw opening (about x)
        row[401] = static_cast<float>(0.005 * jr.normal());
        row[402] = static_cast<float>(0.005 * jr.normal());
      }
      io::write_npy((tmp.path / "param" / (id + ".npy")).string(), p.data(), {1, T, io::kMeadWidth});
      io::Audio a;
      a.sample_rate = u.sample_rate;
      a.samples.resize(u.samples.size());
      std::transform(u.samples.begin(), u.samples.end(), a.samples.begin(), [](int16_t x) { return float(x) / 32768.0f; });
      io::write_wav_pcm16((tmp.path / "wav" / (id + ".wav")).string(), a);
      seq_json[id] = {{"text", text}, {"frames", T}, {"samples", u.samples.size()}, {"voice", u.voice},
                      {"emotion", io::mead_emotions()[static_cast<size_t>(emotion)]},
                      {"intensity", io::mead_intensities()[static_cast<size_t>(intensity)]}};
      ++sum.sequences;
      sum.frames += T;
      sum.audio_seconds += dur;
      prog.tick();
    }
  }
  // regions/lve.txt (the lips) and fdd.txt (forehead ∪ eye region), as ProbTalk3D ships
  // datasets/regions/ (indices joined by ", ").
  const HeadTopology topo = make_head_topology(model.vertices);
  const auto regions = head_regions(topo);
  const std::vector<int32_t> upper = write_index_regions(tmp.path / "regions", regions);
  {  // regions.json (read first): the same regions and the synthetic head's lip pair, which is
     // not FLAME's 3533/3509
    io::RegionSet rs;
    rs.regions.emplace("lips", regions.at("lips"));
    rs.regions.emplace("upper_face", Region::from_indices("upper_face", std::vector<int64_t>(upper.begin(), upper.end()), ""));
    rs.lip_pair = topo.lip_pair;
    rs.source = (tmp.path / "regions.json").string();
    io::write_regions_json(rs.source, rs);
  }
  {
    nlohmann::ordered_json j = synth_json_head("mead-mini", "3dmead", opt, sum);
    j["flame_model"] = "generic_model.npz";
    j["flame_model_note"] = "synthetic, FLAME 2020's array layout (not FLAME: lipbench cannot ship it)";
    j["units"] = "meters";
    j["sequences"] = seq_json;
    write_file_atomic((tmp.path / "synth.json").string(), j.dump(2) + "\n");
  }
  return finish_synth_preset(tmp, opt, sum);
}

}  // namespace lipbench::preprocess
