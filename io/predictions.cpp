#include "io/predictions.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "core/error.hpp"
#include "io/h5store.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;

namespace {

// A folder of a million frames is ~9 hours at 30 fps; more is a wrong --pred, not a sequence.
constexpr size_t kMaxMeshFrames = 1000000;

/// "<id>[_condition_<name>][_sample_<k>]" → id, condition and sample number.
PredictionFile named(const std::string& stem, const std::string& path, bool meshes, const ScanOptions& opt) {
  PredictionFile pf;
  pf.path = path;
  pf.meshes = meshes;
  std::string rest = stem;
  auto s = rest.rfind("_sample_");
  if (s != std::string::npos) {
    const std::string k = rest.substr(s + 8);
    // At most 9 digits: a sample number fits an int32 and no one writes a billion samples.
    if (k.empty() || k.size() > 9 || !std::all_of(k.begin(), k.end(), [](char c) { return c >= '0' && c <= '9'; }))
      throw InputError(path, "sample number '" + k + "' is not a whole number (0 to 999999999); name samples "
                             "<id>[_condition_<name>]_sample_<k>.npy");
    pf.sample = std::stoll(k);
    rest = rest.substr(0, s);
  }
  auto k = rest.find("_condition_");
  if (k != std::string::npos) {
    pf.id = rest.substr(0, k);
    pf.condition = rest.substr(k + 11);
    // FaceDiffuser's <id>_condition_<subject>_<k>: the trailing number is the sample.
    const auto u = pf.condition.rfind('_');
    if (opt.facediffuser_samples && pf.sample < 0 && u != std::string::npos && u > 0 && u + 1 < pf.condition.size() &&
        pf.condition.size() - u - 1 <= 9 &&
        std::all_of(pf.condition.begin() + static_cast<std::ptrdiff_t>(u) + 1, pf.condition.end(),
                    [](char c) { return c >= '0' && c <= '9'; })) {
      pf.sample = std::stoll(pf.condition.substr(u + 1));
      pf.condition = pf.condition.substr(0, u);
    }
  } else {
    pf.id = rest;
  }
  return pf;
}

std::string file_name(const PredictionFile& f) {
  return fs::path(f.path).filename().string() + (f.meshes ? "/" : "");
}

std::string sequence_text(const std::string& id, const std::string& condition) {
  return "sequence '" + id + "'" + (condition.empty() ? "" : " condition '" + condition + "'");
}

/// The distinct conditions of `files` in order of first appearance, "(none)" for none.
std::string condition_list_text(const std::vector<PredictionFile>& files) {
  std::vector<std::string> seen;
  std::string conds;
  for (const auto& f : files) {
    if (std::find(seen.begin(), seen.end(), f.condition) != seen.end()) continue;
    seen.push_back(f.condition);
    conds += (conds.empty() ? "" : ", ") + (f.condition.empty() ? "(none)" : f.condition);
  }
  return conds;
}

/// Refuses a sequence (and condition) whose files mix sample numbers with a file without one, or
/// give one sample twice; orders each id's files by (condition, sample).
void check_samples(PredictionSet& ps) {
  for (auto& [id, files] : ps.by_id) {
    std::map<std::string, std::vector<const PredictionFile*>> groups;
    for (const auto& f : files) groups[f.condition].push_back(&f);
    for (auto& [cond, g] : groups) {
      const PredictionFile* plain = nullptr;
      const PredictionFile* sampled = nullptr;
      std::map<int64_t, const PredictionFile*> by_k;
      for (const PredictionFile* f : g) {
        if (f->sample < 0) {
          plain = f;
          continue;
        }
        sampled = f;
        auto [it, fresh] = by_k.emplace(f->sample, f);
        if (!fresh)
          throw InputError(ps.path, sequence_text(id, cond) + " has sample " + std::to_string(f->sample) + " twice, as " +
                                        file_name(*it->second) + " and as " + file_name(*f) + ": remove one");
      }
      if (plain && sampled)
        throw InputError(ps.path, sequence_text(id, cond) + " has both sample files (" + file_name(*sampled) +
                                      ") and a file without a sample number (" + file_name(*plain) +
                                      "): name all of its predictions _sample_<k>, or none");
    }
  }
  if (!ps.has_samples) return;
  for (auto& [id, files] : ps.by_id)
    std::stable_sort(files.begin(), files.end(), [](const PredictionFile& a, const PredictionFile& b) {
      return a.condition != b.condition ? a.condition < b.condition : a.sample < b.sample;
    });
}

}  // namespace

std::string sample_list_text(const std::vector<const PredictionFile*>& files) {
  std::string out;
  for (const PredictionFile* f : files) out += (out.empty() ? "" : ", ") + std::to_string(f->sample);
  return out;
}

namespace {

bool holds_mesh_file(const fs::path& dir) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    std::error_code ec2;
    if (it->is_regular_file(ec2) && is_mesh_file(it->path().string())) return true;
  }
  return false;
}

/// The frame files of a mesh-folder prediction in frame order, refusing names that leave the
/// order ambiguous (no number, or two files with one number).
std::vector<std::string> ordered_frames(const std::string& dir) {
  std::vector<std::string> frames = list_frame_files(dir);
  if (frames.size() > kMaxMeshFrames)
    throw InputError(dir, "holds " + std::to_string(frames.size()) + " mesh files; a sequence has at most " +
                              std::to_string(kMaxMeshFrames) + " frames");
  std::string prev, digits;
  for (size_t t = 0; t < frames.size(); ++t) {
    const std::string name = fs::path(frames[t]).filename().string();
    if (!frame_number(frames[t], digits))
      throw InputError(dir, "mesh file '" + name + "' has no frame number in its name (name the frames frame_0.obj, "
                            "frame_1.obj, ...; they are read in numeric order)");
    // list_frame_files sorts by number, so files sharing a number are neighbours.
    if (t > 0 && digits == prev)
      throw InputError(dir, "mesh files '" + fs::path(frames[t - 1]).filename().string() + "' and '" + name +
                                "' have the same frame number " + (digits.empty() ? "0" : digits));
    if (fs::path(name).extension() == ".stl" || fs::path(name).extension() == ".STL")
      throw InputError(frames[t], "STL frames are not read: STL merges identical corner points, so its vertices are "
                                  "not in the template's order; write .obj, .ply or .off");
    prev = digits;
  }
  return frames;
}

VertexArray load_mesh_frames(const std::string& dir, int64_t expected_vertices) {
  const std::vector<std::string> frames = ordered_frames(dir);
  std::vector<float> buf;
  int64_t V = 0;
  for (size_t t = 0; t < frames.size(); ++t) {
    std::vector<float> pos = read_mesh_positions(frames[t]);  // NaN/Inf → FormatError naming the file
    const auto v = static_cast<int64_t>(pos.size() / 3);
    if (t == 0) {
      V = v;
      if (expected_vertices > 0 && V != expected_vertices)
        throw FormatError(frames[t], "frame 0 has " + std::to_string(V) + " vertices, expected " +
                                         std::to_string(expected_vertices));
      // Reserve up to 256 MiB from the first frame; larger sequences grow as they are read, so a
      // huge folder of small files cannot make one giant allocation up front.
      buf.reserve(std::min(frames.size() * pos.size(), size_t{1} << 26));
    } else if (v != V) {
      throw FormatError(frames[t], "frame " + std::to_string(t) + " has " + std::to_string(v) + " vertices, but frame 0 (" +
                                       fs::path(frames[0]).filename().string() + ") has " + std::to_string(V) +
                                       "; every frame of a sequence must have the same vertices");
    }
    buf.insert(buf.end(), pos.begin(), pos.end());
  }
  return VertexArray::from_vector(std::move(buf), static_cast<int64_t>(frames.size()), V);
}

}  // namespace

PredictionSet scan_predictions(const std::string& path, const ScanOptions& opt) {
  PredictionSet ps;
  ps.path = path;
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) {
    if (!is_store(path))
      throw UnsupportedFormatError(path,
                       "predictions must be a folder (of .npy files and/or per-frame mesh folders) or a lipbench .h5 store");
    ps.kind = "h5";
    for (const auto& id : store_sequence_ids(path)) ps.by_id[id].push_back({id, "", path});
    if (ps.by_id.empty()) throw InputError(path, "the prediction store holds no sequences");
    return ps;
  }
  if (!fs::is_directory(path, ec)) {
    if (!fs::exists(path, ec)) throw NotFoundError(path, "prediction folder not found");
    throw InputError(path, "prediction folder not found");
  }
  std::vector<fs::path> files, mesh_dirs;
  for (const auto& e : fs::directory_iterator(path)) {
    ps.names.insert(e.path().filename().string());
    std::error_code ec2;
    if (e.is_regular_file(ec2) && e.path().extension() == opt.extension) files.push_back(e.path());
    else if (e.is_directory(ec2) && holds_mesh_file(e.path())) mesh_dirs.push_back(e.path());
    else ps.ignored.push_back(e.path().filename().string());
  }
  std::sort(files.begin(), files.end());
  std::sort(mesh_dirs.begin(), mesh_dirs.end());
  ps.kind = mesh_dirs.empty() ? "folder" : files.empty() ? "meshes" : "folder+meshes";
  for (const auto& f : files) {
    PredictionFile pf = named(f.stem().string(), f.string(), false, opt);
    ps.has_samples = ps.has_samples || pf.sample >= 0;
    ps.by_id[pf.id].push_back(pf);
  }
  for (const auto& d : mesh_dirs) {
    PredictionFile pf = named(d.filename().string(), d.string(), true, opt);
    ps.has_samples = ps.has_samples || pf.sample >= 0;
    auto& same_id = ps.by_id[pf.id];
    // The same sequence twice would be scored from whichever came first: refuse rather than guess.
    for (const auto& other : same_id)
      if (other.condition == pf.condition && other.sample == pf.sample)
        throw InputError(path, "sequence '" + d.filename().string() + "' is given twice, as " +
                                   fs::path(other.path).filename().string() + " and as the mesh folder " +
                                   d.filename().string() + "/: remove one");
    same_id.push_back(pf);
  }
  if (ps.by_id.empty())
    throw InputError(path, "no predictions (<subject>_<sentence>[_condition_<name>]" + opt.extension + ", or such a folder of per-frame "
                           "meshes) in the folder");
  check_samples(ps);
  return ps;
}

std::vector<PredictionFile> select_condition(const PredictionSet& ps, const std::string& condition) {
  std::vector<PredictionFile> out;
  for (const auto& [id, files] : ps.by_id) {
    if (condition.empty()) {
      if (std::any_of(files.begin(), files.end(), [&](const PredictionFile& f) { return f.condition != files.front().condition; }))
        throw InputError(ps.path, "sequence '" + id + "' has predictions for several conditions (" +
                                      condition_list_text(files) +
                                      "); choose one with " + option_ref("condition") + " NAME, or " + option_ref("condition") + " all to score every one");
      out.insert(out.end(), files.begin(), files.end());
    } else {
      const size_t before = out.size();
      for (const auto& f : files)
        if (f.condition == condition) out.push_back(f);
      if (out.size() == before)
        throw InputError(ps.path, "sequence '" + id + "' has no prediction for condition '" + condition + "' (has: " +
                                      condition_list_text(files) + ")");
    }
  }
  return out;
}

std::vector<PredictionFile> select_sample(const PredictionSet& ps, const std::vector<PredictionFile>& files, int64_t sample) {
  if (!ps.has_samples)
    throw OptionError("sample", ps.path + " holds no sample files (<id>[_condition_<name>]_sample_<k>.npy)");
  std::map<std::pair<std::string, std::string>, std::vector<const PredictionFile*>> groups;
  std::vector<std::pair<std::string, std::string>> order;
  for (const auto& f : files) {
    auto key = std::make_pair(f.id, f.condition);
    if (!groups.count(key)) order.push_back(key);
    groups[key].push_back(&f);
  }
  std::vector<PredictionFile> out;
  for (const auto& key : order) {
    const auto& g = groups.at(key);
    if (g.front()->sample < 0)
      throw OptionError("sample", sequence_text(key.first, key.second) + " in " + ps.path + " has no sample files (" +
                                       file_name(*g.front()) + ")");
    auto it = std::find_if(g.begin(), g.end(), [&](const PredictionFile* f) { return f->sample == sample; });
    if (it == g.end())
      throw OptionError("sample", sequence_text(key.first, key.second) + " in " + ps.path + " has no sample " +
                                       std::to_string(sample) + " (has: " + sample_list_text(g) + ")");
    out.push_back(**it);
  }
  return out;
}

std::vector<PredictionFile> select_predictions(const PredictionSet& ps, const std::string& condition, int64_t sample) {
  std::vector<PredictionFile> out = select_condition(ps, condition);
  if (sample >= 0) return select_sample(ps, out, sample);
  for (size_t i = 0; i < out.size(); ++i)
    if (out[i].sample >= 0) {
      std::vector<const PredictionFile*> g;
      for (size_t j = i; j < out.size() && out[j].id == out[i].id; ++j) g.push_back(&out[j]);
      if (g.size() > 1)
        throw InputError(ps.path, sequence_text(out[i].id, out[i].condition) + " has several samples (" +
                                      sample_list_text(g) + "); choose one with " + option_ref("sample") + " K");
    }
  return out;
}

VertexArray load_prediction(const PredictionSet& ps, const PredictionFile& f, int64_t expected_vertices,
                            bool scan_finite, double* fps, DType* dtype) {
  if (fps) *fps = 0;
  if (ps.kind == "h5") {
    Sequence s = read_store_sequence(f.path, f.id);
    if (expected_vertices > 0 && s.vertices.vertices != expected_vertices)
      throw FormatError(f.path + ":" + f.id, "has " + std::to_string(s.vertices.vertices) + " vertices, expected " +
                                                 std::to_string(expected_vertices));
    if (fps) *fps = s.fps;
    return s.vertices;
  }
  if (f.meshes) return load_mesh_frames(f.path, expected_vertices);
  return load_vertices_npy(f.path, expected_vertices, scan_finite, dtype);
}

}  // namespace lipbench::io
