#include "core/fs_probe.hpp"
#include "io/dataset_loader.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/h5store.hpp"
#include "io/mapped_file.hpp"
#include "io/mead_layout.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "io/regions.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;
namespace {

std::string key_str(const PyValue& k, const std::string& file) {
  if (k.is_str()) return k.as_str();
  if (k.is_bytes()) return k.as_bytes();
  if (k.is_int()) return std::to_string(k.as_int());
  throw FormatError(file, "unexpected dict key of type " + k.kind_name());
}

const PyValue::Dict& dict_of(const PyValue& v, const std::string& file, const std::string& what) {
  if (!v.is_dict()) throw FormatError(file, what + " is a " + v.kind_name() + ", expected a dict");
  return v.as_dict();
}

}  // namespace

std::map<std::string, Template> read_templates_pkl(const std::string& path) {
  PyValue v = read_pickle(path);
  std::map<std::string, Template> out;
  for (const auto& [k, arr] : dict_of(v, path, "templates")) {
    std::string subject = key_str(k, path);
    if (!arr.is_array()) throw FormatError(path, "template of '" + subject + "' is a " + arr.kind_name());
    const NdArray& a = arr.as_array();
    int64_t V = 0;
    if (a.shape.size() == 2 && a.shape[1] == 3) V = a.shape[0];
    else if (a.shape.size() == 1 && a.shape[0] % 3 == 0) V = a.shape[0] / 3;
    else throw FormatError(path, "template of '" + subject + "' has shape that is not (V, 3)");
    Template t;
    t.subject = subject;
    t.vertices = V;
    t.positions = a.to_float();
    for (float x : t.positions)  // a non-finite float64 stays non-finite in float32
      if (!std::isfinite(x)) throw FormatError(path, "NaN/Inf in the template of '" + subject + "'");
    // The file's own precision for the metrics (VOCASET/FaceFormer store float64); a float32
    // array widens exactly.
    t.positions_f64 = a.to_double();
    out.emplace(subject, std::move(t));
  }
  if (out.empty()) throw FormatError(path, "no templates in file");
  return out;
}

namespace {

void pick_up_regions(Dataset& d, const fs::path& dir, int64_t V) {
  for (const char* name : {"regions.json", "masks.pkl", "FLAME_masks.pkl"}) {
    fs::path p = dir / name;
    if (!is_file(p)) continue;
    RegionSet rs = read_regions(p.string(), V);
    d.regions = rs.regions;
    d.lip_pair = rs.lip_pair;
    d.regions_source = p.string();
    return;  // the first found wins: regions.json (lipbench's own, with the lip pair) first
  }
}

int64_t dataset_vertices(const Dataset& d) {
  if (!d.templates.empty()) return d.templates.begin()->second.vertices;
  if (!d.sequences.empty()) return d.sequences.begin()->second.vertices.vertices;
  return 0;
}

void check_vertex_counts(const Dataset& d) {
  for (const auto& [id, s] : d.sequences) {
    auto t = d.templates.find(s.subject);
    if (t != d.templates.end() && t->second.vertices != s.vertices.vertices)
      throw FormatError(s.source, "sequence '" + id + "' has " + std::to_string(s.vertices.vertices) +
                                      " vertices but the template of '" + s.subject + "' has " +
                                      std::to_string(t->second.vertices));
  }
}

void pick_up_splits(Dataset& d, const fs::path& dir) {
  fs::path sp = dir / "splits.json";
  if (is_file(sp)) {
    apply_splits_file(d, sp.string());
    return;
  }
  // The layout's standard split: a rule's subjects × its sentence numbers, the number read from the
  // sentence name as the layout's own loader reads it.
  const std::map<std::string, SplitRule>* rules = &vocaset_standard_split();
  int (*sentence_number)(const std::string&) = [](const std::string& sentence) {  // "sentence02" → 2
    return sentence.rfind("sentence", 0) == 0 ? std::atoi(sentence.c_str() + 8) : 0;
  };
  if (d.layout == "multiface") {  // FaceDiffuser's Multiface split (docs/FORMATS.md)
    rules = &multiface_standard_split();
    sentence_number = [](const std::string& sentence) {  // int(key.split(".")[0].split("_")[-1])
      return std::atoi(sentence.c_str());
    };
  } else if (d.layout == "scantalk") {  // ScanTalk's subject split: every sequence of a subject
    rules = &scantalk_standard_split();
  } else if (d.layout == "biwi") {  // CodeTalker's and FaceFormer's BIWI split (docs/FORMATS.md)
    rules = &biwi_standard_split();
    sentence_number = [](const std::string& sentence) {  // "e37" → 37, as int(name[-2:])
      return sentence.empty() ? 0 : std::atoi(sentence.c_str() + 1);
    };
  }
  for (const auto& [split, rule] : *rules)
    for (const auto& [id, s] : d.sequences) {
      if (std::find(rule.subjects.begin(), rule.subjects.end(), s.subject) == rule.subjects.end()) continue;
      if (rule.every_sentence) {
        d.splits[split].insert(id);
        continue;
      }
      const int n = sentence_number(s.sentence);
      if (n >= rule.first_sentence && n <= rule.last_sentence) d.splits[split].insert(id);
    }
}

std::string list_some(const fs::path& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  std::string s;
  for (size_t i = 0; i < names.size() && i < 6; ++i) s += (i ? ", " : "") + names[i];
  if (names.size() > 6) s += ", ...";
  return names.empty() ? "an empty folder" : s;
}

// ---- raw VOCASET ----
Dataset load_vocaset_raw(const fs::path& dir, const LoadOptions& opt) {
  Dataset d;
  d.path = dir.string();
  d.layout = "vocaset_raw";
  d.fps = opt.data_fps > 0 ? opt.data_fps : 60.0;
  const std::string verts_path = (dir / "data_verts.npy").string();
  const std::string idx_path = (dir / "subj_seq_to_idx.pkl").string();
  auto mapped = MappedFile::open(verts_path);
  NdArray verts = parse_npy(mapped->data(), mapped->size(), mapped, verts_path);
  int64_t N = 0, V = 0;
  if (verts.shape.size() == 3 && verts.shape[2] == 3) {
    N = verts.shape[0];
    V = verts.shape[1];
  } else if (verts.shape.size() == 2 && verts.shape[1] % 3 == 0) {
    N = verts.shape[0];
    V = verts.shape[1] / 3;
  } else {
    throw FormatError(verts_path, "expected shape (N, V, 3)");
  }
  if (!verts.is_c_float32())
    throw FormatError(verts_path, "expected little-endian float32 in C order (VOCASET's dtype), got " +
                                      verts.dtype.descr() + (verts.fortran_order ? " Fortran order" : ""));
  auto base = reinterpret_cast<const float*>(verts.bytes);
  if (reinterpret_cast<uintptr_t>(base) % alignof(float) != 0)
    throw FormatError(verts_path, "array data is not 4-byte aligned in the file");

  if (is_file(dir / "templates.pkl")) d.templates = read_templates_pkl((dir / "templates.pkl").string());

  PyValue idx = read_pickle(idx_path);
  for (const auto& [sk, sentences] : dict_of(idx, idx_path, "subj_seq_to_idx")) {
    std::string subject = key_str(sk, idx_path);
    for (const auto& [qk, frames] : dict_of(sentences, idx_path, "entry of '" + subject + "'")) {
      std::string sentence = key_str(qk, idx_path);
      std::vector<std::pair<int64_t, int64_t>> fr;  // (frame, row)
      for (const auto& [fk, row] : dict_of(frames, idx_path, "entry of '" + subject + "/" + sentence + "'")) {
        if (!fk.is_int() || !row.is_int())
          throw FormatError(idx_path, "frame → row entries of '" + subject + "/" + sentence + "' must be ints");
        fr.emplace_back(fk.as_int(), row.as_int());
      }
      if (fr.empty()) continue;
      std::sort(fr.begin(), fr.end());
      for (const auto& [f, r] : fr)
        if (r < 0 || r >= N)
          throw FormatError(idx_path, subject + "/" + sentence + " frame " + std::to_string(f) + " → row " +
                                          std::to_string(r) + " outside data_verts (" + std::to_string(N) + " rows)");
      Sequence s;
      s.subject = subject;
      s.sentence = sentence;
      s.id = subject + "_" + sentence;
      s.fps = d.fps;
      s.source = verts_path;
      const int64_t T = static_cast<int64_t>(fr.size());
      int64_t step = T > 1 ? fr[1].second - fr[0].second : 1;
      bool uniform = step >= 1;
      for (int64_t t = 1; t < T && uniform; ++t) uniform = fr[t].second - fr[t - 1].second == step;
      if (uniform) {  // the usual case: consecutive rows — a view into the map
        s.vertices.owner = verts.owner;
        s.vertices.pages = mapped;
        s.vertices.data = base + fr[0].second * V * 3;
        s.vertices.frames = T;
        s.vertices.vertices = V;
        s.vertices.frame_stride = step * V * 3;
      } else {
        std::vector<float> buf(static_cast<size_t>(T * V * 3));
        for (int64_t t = 0; t < T; ++t)
          std::copy_n(base + fr[t].second * V * 3, V * 3, buf.data() + t * V * 3);
        s.vertices = VertexArray::from_vector(std::move(buf), T, V);
      }
      if (opt.verify_finite) {
        check_finite_vertices(s.vertices, verts_path + " (" + s.id + ")");
        s.vertices.release_pages();
      }
      d.sequences.emplace(s.id, std::move(s));
    }
  }
  if (opt.load_audio && is_file(dir / "raw_audio_fixed.pkl")) {
    const std::string ap = (dir / "raw_audio_fixed.pkl").string();
    PyValue audio = read_pickle(ap);
    for (const auto& [sk, sentences] : dict_of(audio, ap, "raw_audio")) {
      std::string subject = key_str(sk, ap);
      for (const auto& [qk, entry] : dict_of(sentences, ap, "entry of '" + subject + "'")) {
        std::string id = subject + "_" + key_str(qk, ap);
        auto it = d.sequences.find(id);
        if (it == d.sequences.end()) continue;
        const PyValue* a = entry.get("audio");
        const PyValue* sr = entry.get("sample_rate");
        if (!a || !sr || !a->is_array()) throw FormatError(ap, "entry '" + id + "' lacks 'audio' or 'sample_rate'");
        const NdArray& arr = a->as_array();
        std::vector<float> samples = arr.to_float();
        if (arr.dtype.kind == 'i' && arr.dtype.itemsize == 2)
          for (float& x : samples) x /= 32768.0f;
        it->second.audio = std::move(samples);
        it->second.sample_rate = static_cast<int>(sr->as_int());
      }
    }
  }
  if (d.sequences.empty()) throw FormatError(idx_path, "no sequences listed");
  return d;
}

// ---- FaceFormer layout ----
Dataset load_faceformer(const fs::path& dir, const LoadOptions& opt) {
  Dataset d;
  d.path = dir.string();
  d.layout = "faceformer";
  d.fps = opt.data_fps > 0 ? opt.data_fps : 60.0;  // FaceFormer keeps VOCASET's 60 fps on disk
  if (is_file(dir / "templates.pkl")) d.templates = read_templates_pkl((dir / "templates.pkl").string());
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir / "vertices_npy"))
    if (e.path().extension() == ".npy") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    Sequence s;
    s.id = f.stem().string();
    std::tie(s.subject, s.sentence) = split_sequence_id(s.id);
    auto t = d.templates.find(s.subject);
    s.vertices = load_vertices_npy(f.string(), t != d.templates.end() ? t->second.vertices : 0, opt.verify_finite);
    s.fps = d.fps;
    s.source = f.string();
    if (opt.load_audio) {
      fs::path wav = dir / "wav" / (s.id + ".wav");
      if (is_file(wav)) {
        Audio a = read_audio(wav.string());
        s.audio = std::move(a.samples);
        s.sample_rate = a.sample_rate;
      }
    }
    d.sequences.emplace(s.id, std::move(s));
  }
  if (d.sequences.empty()) throw InputError((dir / "vertices_npy").string(), "no .npy sequences");
  return d;
}

// ---- BIWI, processed as CodeTalker / FaceFormer ship it ----
/// "F2_e37" style names: a subject (F or M and a number) and a sentence e01..e40.
bool is_biwi_name(const std::string& stem) {
  const size_t u = stem.find('_');
  if (u == std::string::npos || !is_biwi_subject(stem.substr(0, u)) || u + 4 != stem.size() || stem[u + 1] != 'e') return false;
  return std::isdigit(static_cast<unsigned char>(stem[u + 2])) && std::isdigit(static_cast<unsigned char>(stem[u + 3]));
}

/// vertices_npy/ holds at least one .npy and every .npy is named <F|M><n>_e<NN>.
bool looks_like_biwi(const fs::path& dir) {
  std::error_code ec;
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir / "vertices_npy", ec)) {
    if (e.path().extension() != ".npy") continue;
    if (!is_biwi_name(e.path().stem().string())) return false;
    ++n;
  }
  return n > 0;
}

Dataset load_biwi(const fs::path& dir, const LoadOptions& opt) {
  LoadOptions o = opt;
  if (o.data_fps <= 0) o.data_fps = kBiwiFps;  // both the scans and CodeTalker's predictions are 25 fps
  Dataset d = load_faceformer(dir, o);
  d.layout = "biwi";
  return d;
}

/// A peer's index file (CodeTalker's lve.txt / fdd.txt: indices joined by ", ", read by
/// read_regions) as the region `name`.
Region index_file_region(const fs::path& p, const std::string& name, int64_t V) {
  RegionSet one = read_regions(p.string(), V);
  Region r = std::move(one.regions.begin()->second);
  r.name = name;
  return r;
}

/// BIWI/regions/lve.txt → "lips", fdd.txt → "upper_face" (CodeTalker's main/cal_metric.py reads
/// both as indices joined by ", "); the regions of regions.json or masks.pkl win when present.
void pick_up_biwi_regions(Dataset& d, const fs::path& dir, int64_t V) {
  const fs::path rd = dir / "regions";
  const std::pair<const char*, const char*> files[] = {{"lve.txt", "lips"}, {"fdd.txt", "upper_face"}};
  std::map<std::string, Region> regions;
  for (const auto& [file, name] : files)
    if (is_file(rd / file)) regions.emplace(name, index_file_region(rd / file, name, V));
  if (regions.empty()) return;
  d.regions = std::move(regions);
  d.lip_pair.reset();
  d.regions_source = rd.string();
}

// ---- Multiface, processed as FaceDiffuser ships it (data/multiface/) ----
/// "<n>_<NN>": a subject number and a sentence number (FaceDiffuser's data/multiface/preprocess.py
/// writes "<subject>_<NN>.npy", NN = 01..50).
bool is_number_pair_name(const std::string& stem) {
  const size_t u = stem.find('_');
  if (u == std::string::npos || u == 0 || u + 1 == stem.size() || stem.find('_', u + 1) != std::string::npos) return false;
  for (size_t i = 0; i < stem.size(); ++i)
    if (i != u && !std::isdigit(static_cast<unsigned char>(stem[i]))) return false;
  return true;
}

/// regions/weighted_mouth_mask.txt beside vertices_npy/, or every .npy named <n>_<NN>.
bool looks_like_multiface(const fs::path& dir) {
  if (is_file(dir / "regions" / "weighted_mouth_mask.txt")) return true;
  std::error_code ec;
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir / "vertices_npy", ec)) {
    if (e.path().extension() != ".npy") continue;
    if (!is_number_pair_name(e.path().stem().string())) return false;
    ++n;
  }
  return n > 0;
}

/// The template key of a numbered subject: the name as written, else the key with the same number
/// ("01" ↔ "1": preprocess.py names files with two digits, templates.pkl's keys are "1".."13").
std::string numbered_subject(const std::map<std::string, Template>& templates, const std::string& subject) {
  if (templates.count(subject)) return subject;
  const int n = std::atoi(subject.c_str());
  for (const auto& [k, t] : templates)
    if (!k.empty() && std::all_of(k.begin(), k.end(), [](unsigned char c) { return std::isdigit(c); }) &&
        std::atoi(k.c_str()) == n)
      return k;
  return subject;
}

/// Vertex files of `vdir` (`<id>.npy`), the subject from `subject_of(id)`, audio from `wav_dir`.
template <class SubjectOf, class Keep>
void load_npy_folder(Dataset& d, const fs::path& vdir, const fs::path& wav_dir, const LoadOptions& opt,
                     SubjectOf subject_of, Keep keep) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(vdir))
    if (e.path().extension() == ".npy" && keep(e.path().stem().string())) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    Sequence s;
    s.id = f.stem().string();
    std::tie(s.subject, s.sentence) = split_sequence_id(s.id);
    s.subject = subject_of(s.subject);
    auto t = d.templates.find(s.subject);
    s.vertices = load_vertices_npy(f.string(), t != d.templates.end() ? t->second.vertices : 0, opt.verify_finite);
    s.fps = d.fps;
    s.source = f.string();
    if (opt.load_audio) {
      const fs::path wav = wav_dir / (s.id + ".wav");
      if (is_file(wav)) {
        Audio a = read_audio(wav.string());
        s.audio = std::move(a.samples);
        s.sample_rate = a.sample_rate;
      }
    }
    d.sequences.emplace(s.id, std::move(s));
  }
  if (d.sequences.empty()) throw InputError(vdir.string(), "no .npy sequences");
}

Dataset load_multiface(const fs::path& dir, const LoadOptions& opt) {
  Dataset d;
  d.path = dir.string();
  d.layout = "multiface";
  d.fps = opt.data_fps > 0 ? opt.data_fps : kMultifaceFps;  // FaceDiffuser's README: --output_fps 30
  if (is_file(dir / "templates.pkl")) d.templates = read_templates_pkl((dir / "templates.pkl").string());
  load_npy_folder(
      d, dir / "vertices_npy", dir / "wav", opt,
      [&](const std::string& s) { return numbered_subject(d.templates, s); }, [](const std::string&) { return true; });
  return d;
}

/// One weight per vertex, one per line (numpy.savetxt), as FaceDiffuser's
/// evaluation/compute_objective_metrics.py reads them: vertex i is in the region when weight > threshold.
Region thresholded_region(const fs::path& p, const std::string& name, double threshold, int64_t V) {
  std::ifstream in(p);
  if (!in) throw InputError(p.string(), "cannot open the region weights");
  std::vector<int64_t> idx;
  std::string line;
  int64_t i = 0, lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    char* end = nullptr;
    const double w = std::strtod(line.c_str(), &end);
    if (end == line.c_str() || line.find_first_not_of(" \t\r", static_cast<size_t>(end - line.c_str())) != std::string::npos ||
        !std::isfinite(w))
      throw FormatError(p.string(), "line " + std::to_string(lineno) + " is not a number");
    if (w > threshold) idx.push_back(i);
    ++i;
  }
  if (V > 0 && i != V)
    throw FormatError(p.string(), "has " + std::to_string(i) + " weights, the data has " + std::to_string(V) + " vertices");
  Region r = Region::from_indices(name, std::move(idx), p.string());
  return r;
}

/// regions/weighted_mouth_mask.txt > 0.1 → "lips", regions/forehead_mask.txt > 0.4 → "upper_face"
/// (FaceDiffuser's metric script); regions/lve.txt and fdd.txt (", "-joined indices) → "lve", "fdd".
void pick_up_multiface_regions(Dataset& d, const fs::path& dir, int64_t V) {
  const fs::path rd = dir / "regions";
  std::map<std::string, Region> regions;
  if (is_file(rd / "weighted_mouth_mask.txt"))
    regions.emplace("lips", thresholded_region(rd / "weighted_mouth_mask.txt", "lips", kMultifaceMouthThreshold, V));
  if (is_file(rd / "forehead_mask.txt"))
    regions.emplace("upper_face", thresholded_region(rd / "forehead_mask.txt", "upper_face", kMultifaceForeheadThreshold, V));
  for (const char* stem : {"lve", "fdd"}) {
    const fs::path p = rd / (std::string(stem) + ".txt");
    if (is_file(p)) regions.emplace(stem, index_file_region(p, stem, V));
  }
  if (regions.empty()) return;
  d.regions = std::move(regions);
  d.lip_pair.reset();
  d.regions_source = rd.string();
}

// ---- ScanTalk's converted sets (Datasets/Biwi_6, Datasets/Multiface of miccunifi/ScanTalk) ----
bool looks_like_scantalk(const fs::path& dir) {
  if (!is_dir(dir / "vertices") || !is_dir(dir / "templates")) return false;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir / "templates", ec)) {
    const std::string x = e.path().extension().string();
    if (x == ".obj" || x == ".ply") return true;
  }
  return false;
}

Dataset load_scantalk(const fs::path& dir, const LoadOptions& opt) {
  Dataset d;
  d.path = dir.string();
  d.layout = "scantalk";
  std::vector<fs::path> tpls;
  for (const auto& e : fs::directory_iterator(dir / "templates")) {
    const std::string x = e.path().extension().string();
    if (x == ".obj" || x == ".ply") tpls.push_back(e.path());
  }
  std::sort(tpls.begin(), tpls.end());
  bool biwi = !tpls.empty();
  for (const auto& p : tpls) {
    Template t;
    Mesh m = read_mesh(p.string(), t.positions_f64);  // in double, as trimesh reads it
    t.subject = p.stem().string();  // subject = temp.split(".")[0], as compute_metrics.py names it
    biwi = biwi && is_biwi_subject(t.subject);
    t.vertices = m.vertices();
    t.positions = m.positions;
    if (d.faces.empty()) d.faces = m.faces;
    d.templates.emplace(t.subject, std::move(t));
  }
  if (opt.data_fps > 0) d.fps = opt.data_fps;
  else if (biwi) d.fps = kBiwiFps;  // BIWI's 25 fps: ScanTalk does not resample BIWI (no [::2] as for VOCASET)
  else
    throw InputError(dir.string(), "ScanTalk-converted folder whose subjects are not BIWI's: the frame rate is not "
                                   "in the files or in ScanTalk's code; pass " + option_ref("data_fps"));
  // ScanTalk's loader skips BIWI wavs whose 4th character is 'e' (f[3] != 'e'), and with them their vertices.
  load_npy_folder(
      d, dir / "vertices", dir / "wav", opt, [](const std::string& s) { return s; },
      [&](const std::string& stem) { return !(biwi && stem.size() > 3 && stem[3] == 'e'); });
  return d;
}

/// mouth_indices.npy → "lips", upper_indices.npy → "upper_face" (ScanTalk's src/compute_metrics.py).
void pick_up_scantalk_regions(Dataset& d, const fs::path& dir, int64_t V) {
  std::map<std::string, Region> regions;
  const std::pair<const char*, const char*> files[] = {{"mouth_indices.npy", "lips"}, {"upper_indices.npy", "upper_face"}};
  for (const auto& [file, name] : files) {
    const fs::path p = dir / file;
    if (!is_file(p)) continue;
    NdArray a = read_npy(p.string());
    if (a.shape.size() != 1) throw FormatError(p.string(), "expected a 1-D array of vertex indices");
    Region r = Region::from_indices(name, a.to_int64(), p.string());
    for (int32_t i : r.indices)
      if (i < 0 || (V > 0 && i >= V))
        throw FormatError(p.string(), "region '" + std::string(name) + "': index " + std::to_string(i) + " outside [0, " +
                                          std::to_string(V) + ")");
    regions.emplace(name, std::move(r));
  }
  if (regions.empty()) return;
  d.regions = std::move(regions);
  d.lip_pair.reset();
  d.regions_source = dir.string();
}

// ---- external sequences ----
Dataset load_external(const fs::path& dir, const LoadOptions& opt) {
  if (opt.data_fps <= 0)
    throw InputError(dir.string(), "external-sequence folder: the frame rate is not in the files; pass " + option_ref("data_fps"));
  Dataset d;
  d.path = dir.string();
  d.layout = "external";
  d.fps = opt.data_fps;
  std::string subject = opt.subject.empty() ? fs::absolute(dir).lexically_normal().filename().string() : opt.subject;
  if (subject.empty()) subject = fs::absolute(dir).parent_path().filename().string();
  fs::path tpl;
  for (const char* n : {"template.obj", "template.ply", "template.off", "template.stl"})
    if (is_file(dir / n)) { tpl = dir / n; break; }
  Template t;
  Mesh m = read_mesh(tpl.string(), t.positions_f64);  // the file's values in double, as pickled templates
  t.subject = subject;
  t.vertices = m.vertices();
  t.positions = m.positions;
  d.faces = m.faces;
  const int64_t V = t.vertices;
  d.templates.emplace(subject, std::move(t));

  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(dir)) entries.push_back(e.path());
  std::sort(entries.begin(), entries.end());
  for (const auto& p : entries) {
    Sequence s;
    if (is_dir(p)) {
      std::vector<std::string> frames = list_frame_files(p.string());
      if (frames.empty()) continue;
      std::vector<float> buf;
      buf.reserve(frames.size() * static_cast<size_t>(V) * 3);
      for (const auto& f : frames) {
        std::vector<float> pos = read_mesh_positions(f);
        if (static_cast<int64_t>(pos.size()) != V * 3)
          throw FormatError(f, "has " + std::to_string(pos.size() / 3) + " vertices, the template has " + std::to_string(V));
        buf.insert(buf.end(), pos.begin(), pos.end());
      }
      s.vertices = VertexArray::from_vector(std::move(buf), static_cast<int64_t>(frames.size()), V);
      s.source = p.string();
    } else if (p.extension() == ".npy") {
      s.vertices = load_vertices_npy(p.string(), V, opt.verify_finite);
      s.source = p.string();
    } else {
      continue;
    }
    s.id = p.stem().string();
    s.subject = subject;
    s.sentence = s.id;
    s.fps = d.fps;
    if (opt.load_audio) {
      fs::path wav = dir / (s.id + ".wav");
      if (is_file(wav)) {
        Audio a = read_audio(wav.string());
        s.audio = std::move(a.samples);
        s.sample_rate = a.sample_rate;
      }
    }
    d.sequences.emplace(s.id, std::move(s));
  }
  if (d.sequences.empty()) throw InputError(dir.string(), "no sequences (sub-folders of meshes or .npy files) beside the template");
  return d;
}

}  // namespace

std::pair<std::string, std::string> split_sequence_id(const std::string& id) {
  auto pos = id.rfind('_');
  if (pos == std::string::npos || pos == 0 || pos + 1 == id.size()) return {id, id};
  return {id.substr(0, pos), id.substr(pos + 1)};
}

const std::map<std::string, SplitRule>& vocaset_standard_split() {
  static const std::map<std::string, SplitRule> rules = {
      {"train",
       {{"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170725_00137_TA",
         "FaceTalk_170915_00223_TA", "FaceTalk_170811_03274_TA", "FaceTalk_170913_03279_TA",
         "FaceTalk_170904_03276_TA", "FaceTalk_170912_03278_TA"},
        1,
        40}},
      {"val", {{"FaceTalk_170811_03275_TA", "FaceTalk_170908_03277_TA"}, 21, 40}},
      {"test", {{"FaceTalk_170809_00138_TA", "FaceTalk_170731_00024_TA"}, 21, 40}},
  };
  return rules;
}

void apply_splits_file(Dataset& d, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open splits file");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw FormatError(path, "splits file must be an object of split name → rule");
  const nlohmann::json& splits = j.contains("splits") ? j["splits"] : j;
  for (auto it = splits.begin(); it != splits.end(); ++it) {
    const std::string split = it.key();
    const auto& rule = it.value();
    std::set<std::string>& out = d.splits[split];
    if (rule.is_array()) {  // explicit ids
      for (const auto& id : rule) {
        if (!id.is_string()) throw FormatError(path, "split '" + split + "' must list sequence ids");
        out.insert(id.get<std::string>());
      }
      continue;
    }
    if (!rule.is_object() || !rule.contains("subjects"))
      throw FormatError(path, "split '" + split + "' needs \"subjects\" (and optionally \"sentences\": [first, last])");
    int first = 1, last = 1 << 30;
    if (rule.contains("sentences")) {
      const auto& r = rule["sentences"];
      if (!r.is_array() || r.size() != 2 || !r[0].is_number_integer() || !r[1].is_number_integer())
        throw FormatError(path, "split '" + split + "': \"sentences\" must be [first, last]");
      first = r[0].get<int>();
      last = r[1].get<int>();
    }
    std::set<std::string> subjects;
    for (const auto& s : rule["subjects"]) {
      if (!s.is_string()) throw FormatError(path, "split '" + split + "': subjects must be strings");
      subjects.insert(s.get<std::string>());
    }
    for (const auto& [id, s] : d.sequences) {
      if (!subjects.count(s.subject)) continue;
      int n = 0;
      size_t k = s.sentence.find_first_of("0123456789");
      if (k != std::string::npos) n = std::atoi(s.sentence.c_str() + k);
      if (n >= first && n <= last) out.insert(id);
    }
  }
}

bool is_biwi_subject(const std::string& s) {
  return s.size() >= 2 && (s[0] == 'F' || s[0] == 'M') &&
         std::all_of(s.begin() + 1, s.end(), [](unsigned char c) { return std::isdigit(c); });
}

const std::map<std::string, SplitRule>& biwi_standard_split() {
  static const std::vector<std::string> seen = {"F2", "F3", "F4", "M3", "M4", "M5"};
  static const std::vector<std::string> unseen = {"F1", "F5", "F6", "F7", "F8", "M1", "M2", "M6"};
  static const std::map<std::string, SplitRule> rules = {
      {"train", {seen, 1, 32}},
      {"val", {seen, 33, 36}},
      {"test-a", {seen, 37, 40}},
      {"test-b", {unseen, 37, 40}},
  };
  return rules;
}

const std::map<std::string, SplitRule>& multiface_standard_split() {
  static const std::vector<std::string> seen = {"2", "3", "6", "7", "9", "10", "11", "12", "13"};
  static const std::vector<std::string> unseen = {"1", "4", "5", "8"};
  static const std::map<std::string, SplitRule> rules = {
      {"train", {seen, 1, 40}},
      {"val", {seen, 41, 45}},
      {"test", {seen, 46, 50}},
      {"test-unseen", {unseen, 46, 50}},
  };
  return rules;
}

const std::map<std::string, SplitRule>& scantalk_standard_split() {
  static const std::map<std::string, SplitRule> rules = {
      {"train",
       {{"F1", "F2", "F3", "F4", "F5", "F6", "M1", "M2", "M3", "M4", "20171024", "20180226", "20180227", "20180406",
         "20180418", "20180426", "20180510", "20180927", "20190529"},
        0,
        0,
        true}},
      {"val", {{"F7", "M5", "20190828", "20190521"}, 0, 0, true}},
      {"test", {{"F8", "M6", "20181017", "20180105"}, 0, 0, true}},
  };
  return rules;
}

LayoutDefaults layout_defaults(const Dataset& d) {
  LayoutDefaults out;
  if (d.layout == "multiface" || d.layout == "scantalk") {
    out.pred_fps = d.fps;  // predictions at the data's rate (neither peer resamples)
    out.upper_face = "upper_face";
    out.lip_pair_optional = true;
  }
  if (d.layout == "3dmead") {  // ProbTalk3D: predictions at the data's 25 fps, FDD on regions/fdd.txt
    out.pred_fps = d.fps;
    if (d.regions.count("upper_face")) out.upper_face = "upper_face";
  }
  if (d.layout == "biwi") {
    out.pred_fps = kBiwiFps;
    out.upper_face = "upper_face";
    out.lip_pair_optional = true;
  }
  return out;
}

std::vector<std::string> split_ids(const Dataset& d, const std::string& split) {
  auto it = d.splits.find(split);
  if (it == d.splits.end()) {
    std::string has;
    for (const auto& [k, v] : d.splits) has += (has.empty() ? "" : ", ") + k;
    throw InputError(d.path, "no split '" + split + "' (" + (has.empty() ? "the dataset defines no splits" : "has: " + has) + ")");
  }
  std::vector<std::string> ids;
  for (const auto& id : it->second)
    if (d.sequences.count(id)) ids.push_back(id);
  return ids;
}

std::string detect_layout(const std::string& path) {
  fs::path p(path);
  if (is_file(p)) {
    if (is_store(path)) return "h5";
    throw UnsupportedFormatError(path, "not a dataset: expected a folder (raw VOCASET, FaceFormer layout, external sequences) or a lipbench .h5 store");
  }
  if (!is_dir(p)) throw NotFoundError(path, "no such file or folder");
  if (is_file(p / "data_verts.npy") && is_file(p / "subj_seq_to_idx.pkl")) return "vocaset_raw";
  if (is_dir(p / "vertices_npy"))
    return looks_like_biwi(p) ? "biwi" : looks_like_multiface(p) ? "multiface" : "faceformer";
  if (looks_like_scantalk(p)) return "scantalk";
  if (looks_like_mead(path)) return "3dmead";
  for (const char* n : {"template.obj", "template.ply", "template.off", "template.stl"})
    if (is_file(p / n)) return "external";
  throw InputError(path, "not a dataset folder: found " + list_some(p) +
                             "; expected data_verts.npy + subj_seq_to_idx.pkl (raw VOCASET), vertices_npy/ "
                             "(FaceFormer layout) or template.obj|ply (external sequences)");
}

Dataset load_dataset(const std::string& path, const LoadOptions& opt) {
  std::string layout = detect_layout(path);
  Dataset d;
  if (layout == "h5") {
    d = read_store(path);
    d.path = path;
    d.layout = "h5";
    if (opt.data_fps > 0) {
      d.fps = opt.data_fps;
      for (auto& [id, s] : d.sequences) s.fps = opt.data_fps;
    }
  } else if (layout == "vocaset_raw") {
    d = load_vocaset_raw(path, opt);
  } else if (layout == "faceformer") {
    d = load_faceformer(path, opt);
  } else if (layout == "biwi") {
    d = load_biwi(path, opt);
  } else if (layout == "multiface") {
    d = load_multiface(path, opt);
  } else if (layout == "scantalk") {
    d = load_scantalk(path, opt);
  } else if (layout == "3dmead") {
    d = load_mead(path, opt.flame_model, opt.data_fps, opt.load_audio);
  } else {
    d = load_external(path, opt);
  }
  check_vertex_counts(d);
  if (layout != "h5") {
    if (opt.load_regions) pick_up_regions(d, path, dataset_vertices(d));
    if (opt.load_regions && (layout == "biwi" || layout == "3dmead") && d.regions.empty()) pick_up_biwi_regions(d, path, dataset_vertices(d));
    if (opt.load_regions && layout == "multiface" && d.regions.empty()) pick_up_multiface_regions(d, path, dataset_vertices(d));
    if (opt.load_regions && layout == "scantalk" && d.regions.empty()) pick_up_scantalk_regions(d, path, dataset_vertices(d));
    if (d.faces.empty() && layout == "multiface" && is_file(fs::path(path) / "templates" / "face_template.obj"))
      d.faces = read_mesh((fs::path(path) / "templates" / "face_template.obj").string()).faces;  // FaceDiffuser's mesh
    if (d.faces.empty() && is_file(fs::path(path) / "template.ply")) d.faces = read_mesh((fs::path(path) / "template.ply").string()).faces;
    if (d.faces.empty() && layout == "biwi" && is_file(fs::path(path) / "BIWI.ply"))  // CodeTalker's BIWI/BIWI.ply
      d.faces = read_mesh((fs::path(path) / "BIWI.ply").string()).faces;
    if (layout != "3dmead") pick_up_splits(d, path);  // 3D MEAD: ProbTalk3D's splits (io/mead_layout.cpp)
    else if (is_file(fs::path(path) / "splits.json")) apply_splits_file(d, (fs::path(path) / "splits.json").string());
  }
  return d;
}

}  // namespace lipbench::io
