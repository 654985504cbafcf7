#include "io/mead_layout.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "core/fs_probe.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/flame_model.hpp"
#include "io/ndarray.hpp"
#include "io/npy.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;

const std::vector<std::string>& mead_emotions() {
  static const std::vector<std::string> names = {"neutral", "happy", "sad", "surprised", "fear", "disgusted", "angry", "contempt"};
  return names;
}

const std::vector<std::string>& mead_intensities() {
  static const std::vector<std::string> names = {"level_1", "level_2", "level_3"};
  return names;
}

namespace {

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() <= 6 && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

std::string code_table(const std::vector<std::string>& names) {
  std::string s;
  for (size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + std::to_string(i) + " " + names[i];
  return s;
}

int mead_code(const std::string& field, const std::vector<std::string>& names, const char* what, const std::string& file) {
  if (!all_digits(field) || std::stoi(field) >= static_cast<int>(names.size()))
    throw FormatError(file, std::string(what) + " code '" + field + "' is not in ProbTalk3D's table (" + code_table(names) + ")");
  return std::stoi(field);
}

}  // namespace

MeadName parse_mead_name(const std::string& stem, const std::string& file) {
  const std::vector<std::string> f = split_on(stem, '_');
  if (f.size() != 4 || f[0].empty())
    throw FormatError(file, "is not named <subject>_<seq>_<emotion>_<intensity> (ProbTalk3D's 3D MEAD names, e.g. M003_001_0_0)");
  if (!all_digits(f[1])) throw FormatError(file, "sequence '" + f[1] + "' is not a number (names are <subject>_<seq>_<emotion>_<intensity>)");
  MeadName n;
  n.subject = f[0];
  n.sequence = f[1];
  n.sentence = std::stoi(f[1]);
  n.emotion = mead_code(f[2], mead_emotions(), "emotion", file);
  n.intensity = mead_code(f[3], mead_intensities(), "intensity", file);
  return n;
}

std::vector<std::string> read_mead_split_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the split file");
  std::vector<std::string> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const size_t a = line.find_first_not_of(" \t\r\n\f\v");
    if (a == std::string::npos) continue;  // "rest" has a blank line between its two groups
    const size_t b = line.find_last_not_of(" \t\r\n\f\v");
    const std::string s = line.substr(a, b - a + 1);
    if (s.find_first_of(" \t_") != std::string::npos)
      throw FormatError(path, "line " + std::to_string(lineno) + " '" + s + "' is not a subject name (one subject per line)");
    out.push_back(s);
  }
  return out;
}

const std::map<std::string, std::vector<std::string>>& mead_split_subjects() {
  static const std::vector<std::string> pred = {"M003", "M005", "M007", "M009", "M011", "M012", "M013", "M019",
                                                "M022", "M023", "M024", "M025", "M026", "M027", "M028", "M029",
                                                "M030", "M031", "W009", "W011", "W014", "W015", "W016", "W018",
                                                "W019", "W021", "W023", "W024", "W025", "W026", "W028", "W029"};
  static const std::vector<std::string> val = {"M032", "M033", "M034", "M035", "W033", "W035", "W036"};
  static const std::vector<std::string> test = {"M037", "M039", "M040", "M041", "M042", "W037", "W038", "W040"};
  static const std::map<std::string, std::vector<std::string>> m = [] {
    std::map<std::string, std::vector<std::string>> r;
    r["pred"] = pred;
    std::vector<std::string> rest = val;
    rest.insert(rest.end(), test.begin(), test.end());
    r["rest"] = rest;
    r["prior-train"] = pred;
    r["prior-val"] = val;
    r["prior-test"] = test;
    return r;
  }();
  return m;
}

bool in_mead_sentence_split(const std::string& split, const MeadName& n) {
  const bool neutral = n.emotion == 0;
  const int s = n.sentence;
  if (split == "train") return neutral ? s >= 0 && s <= 32 : s >= 0 && s <= 24;  // range(33) / range(25)
  if (split == "val") return neutral ? s >= 33 && s <= 36 : s >= 25 && s <= 27;
  if (split == "test") return neutral ? s >= 37 && s <= 40 : s >= 28 && s <= 30;
  return false;
}

bool looks_like_mead(const std::string& dir) {
  std::error_code ec;
  const fs::path p = fs::path(dir) / "param";
  if (!is_dir(p)) return false;
  for (const auto& e : fs::directory_iterator(p, ec))
    if (e.path().extension() == ".npy") return true;
  return false;
}

namespace {

/// The split folder `name` in `dir` or beside it (ProbTalk3D keeps datasets/mead-splits-* beside
/// datasets/mead), or "" when neither has it.
fs::path split_folder(const fs::path& dir, const std::string& name) {
  for (const fs::path& p : {dir / name, dir.parent_path() / name})
    if (is_dir(p)) return p;
  return {};
}

/// split name → subjects: the files where present, the built-in lists otherwise.
std::map<std::string, std::vector<std::string>> split_subjects(const fs::path& dir) {
  std::map<std::string, std::vector<std::string>> out = mead_split_subjects();
  const fs::path pred = split_folder(dir, "mead-splits-pred"), prior = split_folder(dir, "mead-splits-prior");
  if (!pred.empty()) {
    if (is_file(pred / "test")) out["pred"] = read_mead_split_file((pred / "test").string());  // what evaluation.py reads
    if (is_file(pred / "rest")) out["rest"] = read_mead_split_file((pred / "rest").string());
  }
  if (!prior.empty())
    for (const char* s : {"train", "val", "test"})
      if (is_file(prior / s)) out[std::string("prior-") + s] = read_mead_split_file((prior / s).string());
  return out;
}

}  // namespace

Dataset load_mead(const std::string& path, const FlameModel* model, double data_fps, bool load_audio) {
  const fs::path dir(path);
  if (model == nullptr)
    throw OptionError("flame_model", path + " holds FLAME parameters (the 3D MEAD layout, param/*.npy): pass " +
                                         option_ref("flame_model") + " generic_model.pkl (FLAME 2020) to turn them into vertices");
  Dataset d;
  d.path = path;
  d.layout = "3dmead";
  d.fps = data_fps > 0 ? data_fps : kMeadFps;
  d.faces = model->faces;
  const int64_t V = model->vertices;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir / "param"))
    if (e.path().extension() == ".npy") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::map<std::string, MeadName> names;
  for (const auto& f : files) {
    const std::string file = f.string();
    const MeadName n = parse_mead_name(f.stem().string(), file);
    const NpyHeader h = read_npy_header(file);
    const auto& s = h.shape;
    const bool shaped = (s.size() == 3 && s[0] == 1 && s[2] == kMeadWidth) || (s.size() == 2 && s[1] == kMeadWidth);
    if (!shaped)
      throw FormatError(file, "has shape " + format_shape(s) + "; the 3D MEAD layout stores (1, T, 403) or (T, 403) = 300 shape + "
                              "100 expression + 3 jaw parameters per frame");
    if (h.dtype.kind != 'f' || (h.dtype.itemsize != 4 && h.dtype.itemsize != 8) || h.fortran_order)
      throw FormatError(file, "has dtype " + h.dtype.descr() + (h.fortran_order ? " in Fortran order" : "") +
                              "; the 3D MEAD parameters are float32 or float64 in C order");
    Sequence q;
    q.id = f.stem().string();
    q.subject = n.subject;
    q.sentence = q.id.substr(n.subject.size() + 1);
    q.fps = d.fps;
    q.source = file;
    q.vertices.frames = s[s.size() - 2];
    q.vertices.vertices = V;
    q.vertices.frame_stride = 3 * V;  // no data: preprocess::mead_vertices computes it per sequence
    if (load_audio) {
      const fs::path wav = dir / "wav" / (q.id + ".wav");
      if (is_file(wav)) {
        Audio a = read_audio(wav.string());
        q.audio = std::move(a.samples);
        q.sample_rate = a.sample_rate;
      }
    }
    names.emplace(q.id, n);
    d.sequences.emplace(q.id, std::move(q));
  }
  if (d.sequences.empty()) throw InputError((dir / "param").string(), "no .npy parameter sequences");
  if (is_file(dir / "templates.pkl")) {
    d.templates = read_templates_pkl((dir / "templates.pkl").string());
  } else {
    for (const auto& [id, n] : names) {
      if (d.templates.count(n.subject)) continue;
      Template t;
      t.subject = n.subject;
      t.vertices = V;
      t.positions = model->v_template;
      t.widen_positions();
      d.templates.emplace(n.subject, std::move(t));
    }
  }
  const auto subjects = split_subjects(dir);
  auto has = [&](const std::string& list, const std::string& subject) {
    const auto& v = subjects.at(list);
    return std::find(v.begin(), v.end(), subject) != v.end();
  };
  for (const char* split : {"train", "val", "test", "prior-train", "prior-val", "prior-test", "rest"}) d.splits[split];
  for (const auto& [id, n] : names) {
    for (const char* split : {"train", "val", "test"})
      if (has("pred", n.subject) && in_mead_sentence_split(split, n)) d.splits[split].insert(id);
    for (const char* split : {"prior-train", "prior-val", "prior-test", "rest"})
      if (has(split, n.subject)) d.splits[split].insert(id);
  }
  return d;
}

}  // namespace lipbench::io
