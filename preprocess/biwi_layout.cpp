// `lipbench preprocess biwi`: raw BIWI → CodeTalker's processed layout (biwi_layout.hpp).
#include "core/fs_probe.hpp"
#include "core/signals.hpp"
#include "preprocess/biwi_layout.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/ndarray.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "preprocess/output_folder.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;
namespace {

constexpr int kWavRate = 44100;  // video2audio.py: ffmpeg ... -ar 44100

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw InputError(p.string(), "cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IOError(p.string(), "read error");
  return ss.str();
}

struct ObjMesh {
  std::vector<double> xyz;     // N×3, as the file's decimal text parses to double
  std::vector<int32_t> faces;  // F×3, zero-based
};

/// The v and f lines of an OBJ, as readObj_my.m takes them (v: exactly x y z; f: the vertex index
/// before any '/', three per face).
ObjMesh read_obj(const fs::path& path) {
  const std::string text = slurp(path);
  ObjMesh m;
  std::istringstream in(text);
  std::string line;
  int64_t lineno = 0;
  std::vector<int64_t> raw_faces;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag)) continue;
    if (tag == "v") {
      std::vector<double> vals;
      std::string tok;
      while (ls >> tok) {
        char* end = nullptr;
        const double x = std::strtod(tok.c_str(), &end);
        if (end == tok.c_str() || *end != '\0')
          throw FormatError(path.string(), "line " + std::to_string(lineno) + ": vertex coordinate '" + tok + "' is not a number");
        vals.push_back(x);
      }
      if (vals.size() != 3)
        throw FormatError(path.string(), "line " + std::to_string(lineno) + ": a vertex needs exactly x y z, got " +
                                             std::to_string(vals.size()) + " numbers");
      m.xyz.insert(m.xyz.end(), vals.begin(), vals.end());
    } else if (tag == "f") {
      std::string tok;
      int n = 0;
      while (ls >> tok) {
        const std::string head = tok.substr(0, tok.find('/'));
        if (head.empty() || head.size() > 10 || !std::all_of(head.begin(), head.end(), [](unsigned char c) { return std::isdigit(c); }))
          throw FormatError(path.string(), "line " + std::to_string(lineno) + ": face index '" + tok + "' is not a positive integer");
        raw_faces.push_back(std::stoll(head) - 1);
        ++n;
      }
      if (n != 3)
        throw FormatError(path.string(), "line " + std::to_string(lineno) + ": faces must be triangles, got " + std::to_string(n) + " indices");
    }
  }
  const int64_t N = static_cast<int64_t>(m.xyz.size() / 3);
  if (N == 0) throw FormatError(path.string(), "no vertices");
  if (raw_faces.empty()) throw FormatError(path.string(), "no faces (the area normalisation needs the triangles)");
  for (int64_t f : raw_faces) {
    if (f < 0 || f >= N)
      throw FormatError(path.string(), "face index " + std::to_string(f + 1) + " outside [1, " + std::to_string(N) + "]");
    m.faces.push_back(static_cast<int32_t>(f));
  }
  return m;
}

/// A .vl frame: uint32 N, then N×3 float32 (creatDataset_BIWI.m: fread 'ulong', then [3, N] 'float').
std::vector<double> read_vl(const fs::path& path, int64_t expected) {
  const std::string b = slurp(path);
  if (b.size() < 4) throw FormatError(path.string(), "shorter than the 4-byte vertex count");
  uint32_t n = 0;
  std::memcpy(&n, b.data(), 4);
  const uint64_t need = 4 + 12ull * n;
  if (b.size() != need)
    throw FormatError(path.string(), "header says " + std::to_string(n) + " vertices (" + std::to_string(need) +
                                         " bytes) but the file has " + std::to_string(b.size()) + " bytes");
  if (static_cast<int64_t>(n) != expected)
    throw FormatError(path.string(), "has " + std::to_string(n) + " vertices, the subject's template has " + std::to_string(expected));
  std::vector<double> xyz(static_cast<size_t>(n) * 3);
  for (size_t i = 0; i < xyz.size(); ++i) {
    float f = 0;
    std::memcpy(&f, b.data() + 4 + 4 * i, 4);
    if (!std::isfinite(f)) throw FormatError(path.string(), "NaN/Inf at vertex " + std::to_string(i / 3));
    xyz[i] = f;
  }
  return xyz;
}

void write_pkl_templates(const std::string& path, const std::map<std::string, std::vector<double>>& t) {
  io::PyValue::Dict d;
  for (const auto& [name, xyz] : t) {
    io::DType f8{'<', 'f', 8};
    d.emplace_back(io::PyValue(name), io::PyValue(io::NdArray::from_bytes(f8, {static_cast<int64_t>(xyz.size() / 3), 3}, false,
                                                                          xyz.data(), xyz.size() * sizeof(double), "")));
  }
  io::write_pickle(path, io::PyValue(std::move(d)));
}

}  // namespace

double biwi_mixed_area(const std::vector<double>& X, const std::vector<int32_t>& T) {
  double total = 0;
  auto P = [&](int32_t v, int k) { return X[static_cast<size_t>(v) * 3 + static_cast<size_t>(k)]; };
  for (size_t f = 0; f + 2 < T.size(); f += 3) {
    const int32_t a = T[f], b = T[f + 1], c = T[f + 2];
    double d23[3], d13[3], d12[3];
    for (int k = 0; k < 3; ++k) {
      d23[k] = P(b, k) - P(c, k);
      d13[k] = P(a, k) - P(c, k);
      d12[k] = P(a, k) - P(b, k);
    }
    auto norm = [](const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
    const double L1 = norm(d23), L2 = norm(d13), L3 = norm(d12);
    const double A1 = std::acos((L2 * L2 + L3 * L3 - L1 * L1) / (2 * L2 * L3));
    const double A2 = std::acos((L1 * L1 + L3 * L3 - L2 * L2) / (2 * L1 * L3));
    const double A3 = std::acos((L1 * L1 + L2 * L2 - L3 * L3) / (2 * L1 * L2));
    const double cA[3] = {0.5 / std::tan(A1), 0.5 / std::tan(A2), 0.5 / std::tan(A3)};
    const double EL2[3] = {L1 * L1, L2 * L2, L3 * L3};
    // Voronoi areas: vertex j from the two edges at it (vp1 = [2,3,1], vp2 = [3,1,2]).
    double At[3] = {0.25 * (EL2[1] * cA[1] + EL2[2] * cA[2]), 0.25 * (EL2[2] * cA[2] + EL2[0] * cA[0]),
                    0.25 * (EL2[0] * cA[0] + EL2[1] * cA[1])};
    // Barycentric shares where an angle is obtuse; Ar = |(X1−X2) × (X1−X3)| (twice the area).
    const double cx = d12[1] * d13[2] - d12[2] * d13[1], cy = d12[2] * d13[0] - d12[0] * d13[2],
                 cz = d12[0] * d13[1] - d12[1] * d13[0];
    const double Ar = std::sqrt(cx * cx + cy * cy + cz * cz);
    for (int j = 0; j < 3; ++j)
      if (cA[j] < 0)
        for (int k = 0; k < 3; ++k) At[k] = k == j ? Ar / 4 : Ar / 8;
    total += At[0] + At[1] + At[2];
  }
  return total;
}

void biwi_normalise(std::vector<double>& X, const std::vector<int32_t>& T, const std::string& what) {
  const size_t N = X.size() / 3;
  for (int32_t v : T)
    if (v < 0 || static_cast<size_t>(v) >= N) throw FormatError(what, "face index " + std::to_string(v) + " outside the mesh");
  const double c = std::cos(std::numbers::pi), s = std::sin(std::numbers::pi);
  for (size_t i = 0; i < N; ++i) {  // V * rotx, rotx = [1 0 0; 0 c -s; 0 s c]
    const double y = X[3 * i + 1], z = X[3 * i + 2];
    X[3 * i + 1] = y * c + z * s;
    X[3 * i + 2] = y * -s + z * c;
  }
  for (int k = 0; k < 3; ++k) {
    double m = 0;
    for (size_t i = 0; i < N; ++i) m += X[3 * i + static_cast<size_t>(k)];
    m /= static_cast<double>(N);
    for (size_t i = 0; i < N; ++i) X[3 * i + static_cast<size_t>(k)] -= m;
  }
  const double area = biwi_mixed_area(X, T);
  if (!std::isfinite(area) || !(area > 0))
    throw FormatError(what, "the surface area is " + std::to_string(area) + " (degenerate triangles?): cannot normalise");
  const double sq = std::sqrt(area);
  for (double& x : X) x /= sq;
}

BiwiSummary make_biwi_layout(const BiwiOptions& opt) {
  const fs::path raw(opt.raw);
  if (!is_dir(raw)) throw InputError(opt.raw, "no such folder");
  if (!is_dir(raw / "faces")) throw InputError((raw / "faces").string(), "missing: expected faces/<subject>/<eNN>/frame_NNN.vl");
  if (!is_dir(raw / "rigid_scans")) throw InputError((raw / "rigid_scans").string(), "missing: expected rigid_scans/<subject>.obj");
  if (opt.out.empty()) throw OptionError("out", "no output folder given");
  const fs::path out(opt.out);
  std::error_code ec;
  if (fs::exists(out, ec) && fs::equivalent(out, raw, ec)) throw InputError(opt.out, "is the raw folder itself");
  refuse_nonempty_output(opt.out, opt.force);

  // Templates (process_BIWI_template.m: every rigid_scans/*.obj; here those with a subject's name).
  std::map<std::string, ObjMesh> meshes;
  for (const auto& e : fs::directory_iterator(raw / "rigid_scans")) {
    if (e.path().extension() != ".obj" || !io::is_biwi_subject(e.path().stem().string())) continue;
    meshes.emplace(e.path().stem().string(), read_obj(e.path()));
  }
  if (meshes.empty()) throw InputError((raw / "rigid_scans").string(), "no <subject>.obj templates (F1.obj, M3.obj, ...)");

  struct Job {
    std::string subject, sentence;
    fs::path dir;
    int64_t frames = 0;
  };
  std::vector<Job> jobs;
  for (const auto& e : fs::directory_iterator(raw / "faces")) {
    const std::string subj = e.path().filename().string();
    if (!e.is_directory() || !io::is_biwi_subject(subj)) continue;
    for (int n = 1; n <= 40; ++n) {  // creatDataset_BIWI.m: e01 … e40
      char sname[8];
      std::snprintf(sname, sizeof sname, "e%02d", n);
      const fs::path dir = e.path() / sname;
      if (!is_dir(dir)) continue;
      int64_t count = 0;
      for (const auto& f : fs::directory_iterator(dir))
        if (f.path().extension() == ".vl") ++count;
      if (count == 0) continue;
      if (!meshes.count(subj))
        throw InputError((raw / "rigid_scans" / (subj + ".obj")).string(), "missing: the template of subject '" + subj + "' (its faces scale every frame)");
      jobs.push_back({subj, sname, dir, count});
    }
  }
  std::sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) { return std::tie(a.subject, a.sentence) < std::tie(b.subject, b.sentence); });
  if (jobs.empty()) throw InputError((raw / "faces").string(), "no sequences (faces/<subject>/<eNN>/*.vl)");

  TempDir tmp{fs::path(opt.out + ".tmp-" + std::to_string(::getpid()))};
  create_temp_tree(tmp, {"vertices_npy", "wav"});
  BiwiSummary sum;
  sum.out = opt.out;

  std::map<std::string, std::vector<double>> templates;
  for (auto& [name, m] : meshes) {
    std::vector<double> x = m.xyz;
    biwi_normalise(x, m.faces, (raw / "rigid_scans" / (name + ".obj")).string());
    templates.emplace(name, std::move(x));
  }
  write_pkl_templates((tmp.path / "templates.pkl").string(), templates);
  sum.subjects = static_cast<int>(templates.size());
  sum.vertices = static_cast<int64_t>(templates.begin()->second.size() / 3);

  Progress prog("preprocess biwi", static_cast<int64_t>(jobs.size()), opt.progress && Progress::default_enabled());
  for (const Job& j : jobs) {
    const ObjMesh& m = meshes.at(j.subject);
    const int64_t N = static_cast<int64_t>(m.xyz.size() / 3);
    std::vector<double> seq;
    seq.reserve(static_cast<size_t>(j.frames * N * 3));
    for (int64_t f = 1; f <= j.frames; ++f) {  // load_mat_to_multiple_vert_np.py: frame_001 … frame_<count>
      check_interrupted();
      char fname[32];
      std::snprintf(fname, sizeof fname, "frame_%03lld.vl", static_cast<long long>(f));
      const fs::path p = j.dir / fname;
      if (!is_file(p))
        throw FormatError(j.dir.string(), "has " + std::to_string(j.frames) + " .vl files but no " + fname +
                                              " (frames must be frame_001.vl … frame_" + std::to_string(j.frames) + ".vl)");
      std::vector<double> x = read_vl(p, N);
      biwi_normalise(x, m.faces, p.string());
      seq.insert(seq.end(), x.begin(), x.end());
    }
    const std::string id = j.subject + "_" + j.sentence;
    const std::string npy = (tmp.path / "vertices_npy" / (id + ".npy")).string();
    if (opt.float32) {
      std::vector<float> f32(seq.begin(), seq.end());
      io::write_npy(npy, f32.data(), {j.frames, N * 3});
    } else {
      io::write_npy(npy, seq.data(), {j.frames, N * 3});
    }
    ++sum.sequences;
    sum.frames += j.frames;

    // video2audio.py: ffmpeg -i videos/<id>.flv -f wav -ar 44100 wav/<id>.wav
    const fs::path wav_in = raw / "videos" / (id + ".wav");
    if (is_file(wav_in)) {
      io::Audio a = io::read_audio(wav_in.string());
      if (a.sample_rate != kWavRate) a = io::resample(a, kWavRate);
      io::write_wav_pcm16((tmp.path / "wav" / (id + ".wav")).string(), a);
      ++sum.wavs;
      sum.audio_seconds += a.duration();
    } else if (is_file(raw / "videos" / (id + ".flv"))) {
      throw InputError((raw / "videos" / (id + ".flv")).string(),
                       "lipbench does not decode Flash video: extract the audio first with 'ffmpeg -i " + id +
                           ".flv -f wav -ar 44100 " + id + ".wav' (CodeTalker's video2audio.py) in the same folder");
    }
    prog.tick();
  }
  prog.done();

  for (const char* side : {"regions/lve.txt", "regions/fdd.txt", "BIWI.ply"}) {
    const fs::path src = raw / side;
    if (!is_file(src)) continue;
    fs::create_directories((tmp.path / side).parent_path(), ec);
    fs::copy_file(src, tmp.path / side, fs::copy_options::overwrite_existing, ec);
    if (ec) throw IOError((tmp.path / side).string(), "cannot copy: " + ec.message());
    sum.copied.push_back(side);
  }
  check_interrupted();
  sum.bytes = folder_bytes(tmp.path);
  move_folder_into_place(tmp, opt.out, opt.force);
  return sum;
}

}  // namespace lipbench::preprocess
