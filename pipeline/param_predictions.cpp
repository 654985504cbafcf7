#include "pipeline/param_predictions.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <unordered_map>
#include <unordered_set>
#include <map>
#include <mutex>
#include <set>
#include <utility>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "core/file_hash.hpp"
#include "io/ndarray.hpp"
#include "io/npy.hpp"
#include "io/npz.hpp"

namespace lipbench::pipeline {
namespace {

// The widths a block must have (0: any whole number > 0).
int64_t fixed_width(const std::string& name) {
  if (name == "jaw" || name == "neck" || name == "global" || name == "trans") return 3;
  if (name == "eyes") return 6;
  return 0;
}

const std::vector<std::string>& block_names() {
  static const std::vector<std::string> names = {"shape", "exp", "jaw", "neck", "global", "eyes", "trans", "skip"};
  return names;
}

std::string blocks_text(const ParamLayout& l) {
  std::string s;
  for (const auto& b : l.blocks) s += (s.empty() ? "" : " + ") + b.name + std::to_string(b.width);
  return s;
}

ParamLayout npy_layout(std::string spec, std::string name, const std::vector<std::pair<std::string, int64_t>>& blocks,
                       std::string source) {
  ParamLayout l;
  l.spec = std::move(spec);
  l.name = std::move(name);
  l.container = "npy";
  l.source = std::move(source);
  for (const auto& [n, w] : blocks) {
    l.blocks.push_back({n, w, l.width});
    l.width += w;
  }
  return l;
}

ParamLayout preset_3dmead() {
  return npy_layout("3dmead", "3dmead", {{"shape", 300}, {"exp", 100}, {"jaw", 3}},
                    "ProbTalk3D @ c7d157a: datasets/3DMEAD_preprocess/process_animation.py, pre_process/param_to_vert.py");
}

ParamLayout npz_layout(const std::string& name, std::string source) {
  ParamLayout l;
  l.spec = name;
  l.name = name;
  l.container = "npz";
  l.source = std::move(source);
  return l;
}

ParamLayout preset_diffposetalk() {
  return npz_layout("diffposetalk", "DiffPoseTalk @ 2c761f1: demo.py save_coef_file (keys exp, pose, shape), "
                                    "utils/common.py get_coef_dict and coef_dict_to_vertices, models/flame.py FLAME.forward");
}

ParamLayout preset_beat2() {
  return npz_layout("beat2", "PantoMatrix (BEAT2) @ c7356f3: emage_utils/motion_io.py (keys poses, expressions, betas, trans), "
                             "emage_utils/fast_render.py (jaw_pose = poses[:, 66:69], leye/reye = poses[:, 69:75])");
}

ParamLayout parse_flame_spec(const std::string& spec) {
  const std::string body = spec.substr(6);
  if (body.empty())
    throw OptionError("pred_params", "'" + spec + "' names no blocks: spell the columns out, e.g. flame:shape300,exp100,jaw3");
  std::vector<std::pair<std::string, int64_t>> blocks;
  for (const std::string& tok : split_on(body, ',')) {
    size_t k = 0;
    while (k < tok.size() && tok[k] >= 'a' && tok[k] <= 'z') ++k;
    std::string name = tok.substr(0, k);
    const std::string digits = tok.substr(k);
    if (name == "expression") name = "exp";
    if (std::find(block_names().begin(), block_names().end(), name) == block_names().end())
      throw OptionError("pred_params", "'" + tok + "' in '" + spec +
                                           "' is not a block: expected shapeN, expN, jaw3, neck3, global3, eyes6, trans3 or skipN");
    if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }) || digits.size() > 6)
      throw OptionError("pred_params", "'" + tok + "' in '" + spec + "': the width after '" + name + "' is not a whole number");
    const int64_t fixed = fixed_width(name);
    int64_t w = digits.empty() ? fixed : std::stoll(digits);
    if (w <= 0)
      throw OptionError("pred_params", "'" + tok + "' in '" + spec + "' needs its width (" + name + "N, N columns)");
    if (fixed > 0 && w != fixed)
      throw OptionError("pred_params", "'" + tok + "' in '" + spec + "': " + name + " is " + std::to_string(fixed) +
                                           " columns (axis-angle" + (name == "trans" ? "" : " per joint") + "), not " +
                                           std::to_string(w));
    if (name == "shape" && w > preprocess::kFlameShapeSpace)
      throw OptionError("pred_params", "'" + tok + "' in '" + spec + "': FLAME has " +
                                           std::to_string(preprocess::kFlameShapeSpace) + " shape directions");
    if (name != "skip")
      for (const auto& b : blocks)
        if (b.first == name) throw OptionError("pred_params", "block '" + name + "' is given twice in '" + spec + "'");
    blocks.emplace_back(name, w);
  }
  return npy_layout(spec, "flame", blocks, "as spelled out in " + spec);
}

std::string shape_text(const io::NdArray& a) { return io::format_shape(a.shape); }

void check_finite(const std::vector<float>& v, int64_t width, const std::string& block, const std::string& file) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      throw InputError(file, block + " of frame " + std::to_string(static_cast<int64_t>(i) / width) + " (column " +
                                 std::to_string(static_cast<int64_t>(i) % width) + ") is " +
                                 (std::isnan(v[i]) ? "NaN" : "infinite"));
}

// The rows × `width` columns of `a` starting at column `first` of its `cols` (row-major floats).
std::vector<float> columns(const std::vector<float>& a, int64_t rows, int64_t cols, int64_t first, int64_t width) {
  std::vector<float> out(static_cast<size_t>(rows * width));
  for (int64_t t = 0; t < rows; ++t)
    std::copy_n(a.begin() + t * cols + first, width, out.begin() + t * width);
  return out;
}

void check_expression(int64_t width, const io::FlameModel& m, const std::string& file) {
  const int64_t room = m.shape_dirs - preprocess::kFlameShapeSpace;
  if (width > room)
    throw InputError(file, "has " + std::to_string(width) + " expression coefficients per frame, but the FLAME model " +
                               m.source + " has " + std::to_string(room));
}

preprocess::FlameParams read_npy_params(const std::string& file, const ParamLayout& l, const io::FlameModel& m) {
  const io::NdArray a = io::read_npy(file);
  int64_t T = 0, W = 0;
  if (a.shape.size() == 2) {
    T = a.shape[0];
    W = a.shape[1];
  } else if (a.shape.size() == 3 && a.shape[0] == 1) {
    T = a.shape[1];
    W = a.shape[2];
  } else {
    throw InputError(file, "has shape " + shape_text(a) + ": FLAME parameters of layout " + l.spec +
                               " are (T, " + std::to_string(l.width) + ") or (1, T, " + std::to_string(l.width) + ")");
  }
  if (W != l.width)
    throw InputError(file, "has " + std::to_string(W) + " parameters per frame, but layout " + l.spec + " is " +
                               std::to_string(l.width) + " wide (" + blocks_text(l) + ")");
  if (T < 1) throw InputError(file, "has no frames");
  const std::vector<float> v = a.to_float();
  preprocess::FlameParams p(T);
  for (const auto& b : l.blocks) {
    if (b.name == "skip") continue;
    std::vector<float> c = columns(v, T, W, b.offset, b.width);
    check_finite(c, b.width, b.name, file);
    if (b.name == "shape") p.shape = std::move(c), p.shape_count = b.width;
    else if (b.name == "exp") check_expression(b.width, m, file), p.expression = std::move(c), p.expression_count = b.width;
    else if (b.name == "jaw") p.jaw_pose = std::move(c);
    else if (b.name == "neck") p.neck_pose = std::move(c);
    else if (b.name == "global") p.global_pose = std::move(c);
    else if (b.name == "eyes") p.eye_pose = std::move(c);
    else if (b.name == "trans") p.translation = std::move(c);
  }
  return p;
}

std::string keys_text(const std::string& file) {
  std::string s;
  for (const auto& k : io::list_npz(file)) s += (s.empty() ? "" : ", ") + k;
  return s.empty() ? "none" : s;
}

// A (T, width) array, or (1, T, width): its rows and floats.
std::pair<int64_t, std::vector<float>> frames_of(const std::map<std::string, io::NdArray>& arrs, const std::string& key,
                                                 int64_t width, const std::string& file, const std::string& what) {
  const auto it = arrs.find(key);
  if (it == arrs.end())
    throw InputError(file, "has no '" + key + "' array (" + what + "; the file has: " + keys_text(file) + ")");
  const io::NdArray& a = it->second;
  const bool two = a.shape.size() == 2, three = a.shape.size() == 3 && a.shape[0] == 1;
  const int64_t w = two ? a.shape[1] : three ? a.shape[2] : -1;
  if (!(two || three) || (width > 0 && w != width) || w < 1)
    throw InputError(file, "'" + key + "' has shape " + shape_text(a) + ", expected (T, " +
                               (width > 0 ? std::to_string(width) : std::string("K")) + ") (" + what + ")");
  const int64_t T = two ? a.shape[0] : a.shape[1];
  std::vector<float> v = a.to_float();
  check_finite(v, w, key, file);
  return {T, std::move(v)};
}

void same_frames(int64_t T, int64_t other, const std::string& key, const std::string& file, const std::string& first) {
  if (other != T)
    throw InputError(file, "'" + key + "' has " + std::to_string(other) + " frames but '" + first + "' has " + std::to_string(T));
}

struct NpzKey {
  const char* key;
  const char* what;
};

// An .npz's expression array (T, K) and pose array (T, pose_width) of the same frames: the params
// with the expression set, and the pose rows.
std::pair<preprocess::FlameParams, std::vector<float>> expression_and_pose(const std::map<std::string, io::NdArray>& arrs,
                                                                           NpzKey exp_key, NpzKey pose_key, int64_t pose_width,
                                                                           const std::string& file, const io::FlameModel& m) {
  auto [T, exp] = frames_of(arrs, exp_key.key, 0, file, exp_key.what);
  const int64_t K = static_cast<int64_t>(exp.size()) / std::max<int64_t>(T, 1);
  auto [Tp, pose] = frames_of(arrs, pose_key.key, pose_width, file, pose_key.what);
  same_frames(T, Tp, pose_key.key, file, exp_key.key);
  if (T < 1) throw InputError(file, "has no frames");
  check_expression(K, m, file);
  preprocess::FlameParams p(T);
  p.expression = std::move(exp);
  p.expression_count = K;
  return {std::move(p), std::move(pose)};
}

preprocess::FlameParams read_diffposetalk(const std::string& file, const io::FlameModel& m) {
  const auto arrs = io::read_npz_members(file, {"exp", "pose", "shape"});
  auto [p, pose] = expression_and_pose(arrs, {"exp", "DiffPoseTalk's expression coefficients, (T, 50)"},
                                       {"pose", "DiffPoseTalk's pose: global rotation 3 + jaw 3, axis-angle"}, 6, file, m);
  const int64_t T = p.frames;
  p.global_pose = columns(pose, T, 6, 0, 3);
  p.jaw_pose = columns(pose, T, 6, 3, 3);
  // shape: demo.py writes the subject's coefficients repeated per frame, (T, 100); one row, (100,)
  // or (1, 100), is taken for every frame.
  if (const auto it = arrs.find("shape"); it != arrs.end()) {
    const io::NdArray& a = it->second;
    const int64_t S = a.shape.empty() ? 0 : a.shape.back();
    const int64_t rows = a.size() / std::max<int64_t>(S, 1);
    if (S < 1 || S > preprocess::kFlameShapeSpace || a.shape.size() > 3 || (rows != 1 && rows != T))
      throw InputError(file, "'shape' has shape " + shape_text(a) + ", expected (T, S), (1, S) or (S,) with S <= 300");
    std::vector<float> s = a.to_float();
    check_finite(s, S, "shape", file);
    if (rows == 1) {
      std::vector<float> all(static_cast<size_t>(T * S));
      for (int64_t t = 0; t < T; ++t) std::copy(s.begin(), s.end(), all.begin() + t * S);
      s = std::move(all);
    }
    p.shape = std::move(s);
    p.shape_count = S;
  }
  return p;
}

preprocess::FlameParams read_beat2(const std::string& file, const io::FlameModel& m) {
  const auto arrs = io::read_npz_members(file, {"expressions", "poses"});
  auto [p, poses] = expression_and_pose(arrs, {"expressions", "BEAT2's FLAME expression coefficients, (T, 100)"},
                                        {"poses", "BEAT2's SMPL-X poses, 55 joints x 3 axis-angle"}, 165, file, m);
  const int64_t T = p.frames;
  p.jaw_pose = columns(poses, T, 165, 66, 3);  // SMPL-X joint 22
  p.eye_pose = columns(poses, T, 165, 69, 6);  // joints 23, 24: left eye, right eye
  return p;
}

struct CachedModel {
  int64_t size = 0, mtime_ns = 0, inode = 0;
  std::shared_ptr<const io::FlameModel> model;
};

}  // namespace

std::vector<ParamLayout> param_layout_presets() { return {preset_3dmead(), preset_diffposetalk(), preset_beat2()}; }

ParamLayout parse_param_layout(const std::string& spec) {
  if (spec.rfind("flame:", 0) == 0) return parse_flame_spec(spec);
  if (spec == "blendshapes")
    throw OptionError("pred_params", "blendshapes needs its channel order: blendshapes:emotalk (UniTalker's and EmoTalk's 52 "
                                     "ARKit names), blendshapes:@FILE or blendshapes:NAME,NAME,...");
  if (spec.rfind("blendshapes:", 0) == 0) {
    ParamLayout l;
    l.spec = spec;
    l.name = "blendshapes";
    l.container = "npy";
    l.channels = io::blendshape_order(spec.substr(12));
    l.width = static_cast<int64_t>(l.channels.size());
    const std::string order = spec.substr(12);
    l.source = order == "emotalk" || order == "unitalker"
                   ? "psyai-net/EmoTalk_release @ 5179b27: render.py model_bsList (the 52 ARKit names, alphabetical), the "
                     "order of UniTalker's 3DETF_blendshape_weight (X-niper/UniTalker @ 2148113 dataset/dataset_config.py)"
                   : "as spelled out in " + spec;
    return l;
  }
  for (const auto& l : param_layout_presets())
    if (l.spec == spec) return l;
  throw OptionError("pred_params", "unknown layout '" + spec +
                                       "': expected 3dmead, diffposetalk, beat2, flame:BLOCKS (e.g. flame:shape300,exp100,jaw3) "
                                       "or blendshapes:ORDER");
}

preprocess::FlameParams read_param_file(const std::string& file, const ParamLayout& layout, const io::FlameModel& model) {
  if (layout.name == "diffposetalk") return read_diffposetalk(file, model);
  if (layout.name == "beat2") return read_beat2(file, model);
  return read_npy_params(file, layout, model);
}

std::shared_ptr<const io::FlameModel> shared_flame_model(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, CachedModel> cache;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::make_shared<const io::FlameModel>(io::read_flame_model(path));
  const int64_t mtime = static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  std::lock_guard<std::mutex> lock(mutex);
  CachedModel& c = cache[path];
  if (!c.model || c.size != st.st_size || c.mtime_ns != mtime || c.inode != static_cast<int64_t>(st.st_ino)) {
    c.model = std::make_shared<const io::FlameModel>(io::read_flame_model(path));
    c.size = st.st_size;
    c.mtime_ns = mtime;
    c.inode = static_cast<int64_t>(st.st_ino);
  }
  return c.model;
}

/// The identities computed ahead: entries keyed by their 300 shape coefficients (compared with
/// ==, as flame_vertices compares frames), a null identity while a thread computes it, the oldest
/// finished ones dropped beyond kKeep.
struct ParamPredictions::IdentityCache {
  static constexpr size_t kKeep = 64;  // 64 × 60 KB for FLAME
  struct Entry {
    std::vector<float> key;
    std::shared_ptr<const preprocess::FlameIdentity> identity;  // null: being computed
  };
  std::mutex mutex;
  std::condition_variable done;
  std::vector<std::string> order;
  std::unordered_map<std::string, size_t> position;
  std::deque<Entry> entries;
  // The files a look-ahead read, kept (at most kAhead) for their own turn so that none is read
  // twice; and the files whose turn has come, which a look-ahead no longer reads.
  static constexpr size_t kAhead = 32;
  std::unordered_map<std::string, preprocess::FlameParams> ahead;
  std::unordered_set<std::string> taken;

  Entry* find(const std::vector<float>& key) {
    for (auto& e : entries)
      if (e.key == key) return &e;
    return nullptr;
  }
};

ParamPredictions::ParamPredictions(ParamLayout layout, std::string model_path, std::shared_ptr<const io::FlameModel> model)
    : layout_(std::move(layout)), model_path_(std::move(model_path)), model_(std::move(model)),
      identities_(std::make_shared<IdentityCache>()) {}

void ParamPredictions::plan(const std::vector<std::string>& files) const {
  if (basis_) return;
  std::lock_guard<std::mutex> lock(identities_->mutex);
  identities_->order = files;
  identities_->position.clear();
  for (size_t i = 0; i < files.size(); ++i) identities_->position.emplace(files[i], i);
  identities_->ahead.clear();  // a new eval reads its files anew (they may have changed)
  identities_->taken.clear();
}

preprocess::FlameParams ParamPredictions::params_of(const std::string& file) const {
  {
    IdentityCache& c = *identities_;
    std::lock_guard<std::mutex> lock(c.mutex);
    if (!c.order.empty()) {
      c.taken.insert(file);
      if (auto it = c.ahead.find(file); it != c.ahead.end()) {  // read by a look-ahead
        preprocess::FlameParams p = std::move(it->second);
        c.ahead.erase(it);
        return p;
      }
    }
  }
  return read_param_file(file, layout_, *model_);
}

std::shared_ptr<const preprocess::FlameIdentity> ParamPredictions::identity_of(const std::string& file,
                                                                               const std::vector<float>& key) const {
  IdentityCache& c = *identities_;
  std::unique_lock<std::mutex> lock(c.mutex);
  if (c.order.empty()) return nullptr;  // no plan: flame_vertices sums it
  for (;;) {
    IdentityCache::Entry* e = c.find(key);
    if (!e) break;
    if (e->identity) return e->identity;
    c.done.wait(lock);  // another thread is computing it
  }
  // Claim this identity and those of the next files of the plan (their shapes read here; a file
  // that cannot be read is left to its own turn, which reports it).
  std::vector<std::vector<float>> keys{key};
  c.entries.push_back({key, nullptr});
  const auto at = c.position.find(file);
  const size_t from = at == c.position.end() ? c.order.size() : at->second + 1;
  const std::vector<std::string> order(c.order.begin() + static_cast<std::ptrdiff_t>(std::min(from, c.order.size())),
                                       c.order.begin() + static_cast<std::ptrdiff_t>(std::min(from + 2 * kIdentityBatch, c.order.size())));
  lock.unlock();
  for (const std::string& next : order) {
    if (keys.size() >= kIdentityBatch) break;
    std::vector<float> k;
    lock.lock();
    const bool skip = c.taken.count(next) > 0;
    const auto kept = c.ahead.find(next);
    const bool have = !skip && kept != c.ahead.end();
    if (have && !kept->second.shape.empty() && kept->second.frames > 0) k = preprocess::flame_identity_key(kept->second, 0);
    lock.unlock();
    if (skip) continue;
    if (!have) {
      preprocess::FlameParams q;
      try {
        q = read_param_file(next, layout_, *model_);
      } catch (const Error&) {
        continue;
      }
      if (!q.shape.empty() && q.frames > 0) k = preprocess::flame_identity_key(q, 0);
      lock.lock();
      if (c.ahead.size() < IdentityCache::kAhead && !c.taken.count(next)) c.ahead.emplace(next, std::move(q));
      lock.unlock();
    }
    if (k.empty()) continue;  // no shape block: nothing to compute ahead
    lock.lock();
    if (!c.find(k)) c.entries.push_back({k, nullptr}), keys.push_back(std::move(k));
    lock.unlock();
  }
  std::vector<preprocess::FlameIdentity> ids;
  std::exception_ptr failed;
  try {
    ids = preprocess::flame_identities(*model_, keys);
  } catch (...) {
    failed = std::current_exception();
  }
  lock.lock();
  std::shared_ptr<const preprocess::FlameIdentity> mine;
  for (size_t i = 0; i < keys.size(); ++i) {
    auto it = std::find_if(c.entries.begin(), c.entries.end(), [&](const IdentityCache::Entry& e) { return e.key == keys[i] && !e.identity; });
    if (it == c.entries.end()) continue;
    if (failed) {
      c.entries.erase(it);
      continue;
    }
    it->identity = std::make_shared<const preprocess::FlameIdentity>(std::move(ids[i]));
    if (i == 0) mine = it->identity;
  }
  while (c.entries.size() > IdentityCache::kKeep && c.entries.front().identity) c.entries.pop_front();
  c.done.notify_all();
  if (failed) std::rethrow_exception(failed);
  return mine;
}

ParamPredictions::ParamPredictions(ParamLayout layout, std::shared_ptr<const io::BlendshapeBasis> basis)
    : layout_(std::move(layout)), model_path_(basis->source), basis_(std::move(basis)) {
  std::map<std::string, int64_t> column;
  for (size_t c = 0; c < layout_.channels.size(); ++c) column[layout_.channels[c]] = static_cast<int64_t>(c);
  std::vector<std::string> extra, missing;
  std::set<std::string> in_basis(basis_->names.begin(), basis_->names.end());
  for (const auto& n : basis_->names) {
    const auto it = column.find(n);
    if (it == column.end()) extra.push_back(n);
    column_of_row_.push_back(it == column.end() ? -1 : it->second);
  }
  for (const auto& n : layout_.channels)
    if (!in_basis.count(n)) missing.push_back(n);
  auto list = [](const std::vector<std::string>& v) {
    std::string s;
    for (size_t i = 0; i < v.size() && i < 8; ++i) s += (i ? ", " : "") + v[i];
    if (v.size() > 8) s += ", ... (" + std::to_string(v.size() - 8) + " more)";
    return s;
  };
  if (!missing.empty() || !extra.empty())
    throw InputError(basis_->source, "its channels are not the predictions' (" + layout_.spec + "): " +
                                         (missing.empty() ? "" : "missing " + list(missing)) +
                                         (missing.empty() || extra.empty() ? "" : "; ") +
                                         (extra.empty() ? "" : "not in the predictions " + list(extra)) +
                                         " (channel names are matched exactly, case included)");
}

std::vector<float> ParamPredictions::blend_vertices(const std::string& file, int64_t* frames) const {
  const io::NdArray a = io::read_npy(file);
  const int64_t C = layout_.width;
  const bool two = a.shape.size() == 2, three = a.shape.size() == 3 && a.shape[0] == 1;
  const int64_t W = two ? a.shape[1] : three ? a.shape[2] : -1;
  if (W != C)
    throw InputError(file, (W < 0 ? "has shape " + io::format_shape(a.shape) : "has " + std::to_string(W) + " weights per frame") +
                               ", but layout " + (layout_.spec.size() > 40 ? layout_.spec.substr(0, 40) + "..." : layout_.spec) +
                               " has " + std::to_string(C) + " channels: blendshape weights are (T, " + std::to_string(C) +
                               ") or (1, T, " + std::to_string(C) + ")");
  const int64_t T = two ? a.shape[0] : a.shape[1];
  if (T < 1) throw InputError(file, "has no frames");
  const std::vector<float> w = a.to_float();
  for (size_t i = 0; i < w.size(); ++i)
    if (!std::isfinite(w[i]))
      throw InputError(file, "weight of channel '" + layout_.channels[i % static_cast<size_t>(C)] + "' in frame " +
                                 std::to_string(static_cast<int64_t>(i) / C) + " is " + (std::isnan(w[i]) ? "NaN" : "infinite"));
  if (frames) *frames = T;
  const int64_t N = basis_->vertices * 3;
  std::vector<float> out(static_cast<size_t>(T * N));
  // neutral + Σ_r w_r · delta_r over the basis's rows in order, in float32 (a multiply, then an
  // add), a zero weight skipped (adding 0 · d changes no float).
  for (int64_t t = 0; t < T; ++t) {
    float* dst = out.data() + t * N;
    std::copy(basis_->neutral.begin(), basis_->neutral.end(), dst);
    for (size_t r = 0; r < column_of_row_.size(); ++r) {
      const float c = w[static_cast<size_t>(t * C + column_of_row_[r])];
      if (c == 0.0f) continue;
      const float* d = basis_->deltas.data() + static_cast<int64_t>(r) * N;
      for (int64_t x = 0; x < N; ++x) dst[x] += c * d[x];
    }
  }
  return out;
}

std::vector<float> ParamPredictions::vertices(const std::string& file, int64_t* frames, int threads) const {
  if (basis_) return blend_vertices(file, frames);
  const preprocess::FlameParams p = params_of(file);
  if (frames) *frames = p.frames;
  try {
    // With a plan (eval), the identity of frame 0's shape comes from the cache, computed with
    // those of the next files' shapes; without one, flame_vertices sums it alone.
    std::shared_ptr<const preprocess::FlameIdentity> known;
    if (!p.shape.empty() && p.frames > 0)
      known = identity_of(file, preprocess::flame_identity_key(p, 0));
    return preprocess::flame_vertices(*model_, p, threads, 64, known.get());
  } catch (const Error&) {
    rethrow_located(file);
  }
}

nlohmann::json ParamPredictions::record() const {
  nlohmann::json r = {{"layout", layout_.spec}, {"container", layout_.container}, {"source", layout_.source}};
  if (basis_) {
    std::error_code ec;
    const std::filesystem::path abs = std::filesystem::absolute(basis_->source, ec);
    r["channels"] = layout_.channels;
    r["basis"] = {{"path", basis_->source},
                  {"abs_path", ec ? basis_->source : abs.lexically_normal().string()},
                  {"kind", basis_->kind},
                  {"vertices", basis_->vertices},
                  {"channels", basis_->names},
                  {"formula", "neutral + sum over the basis's channels of weight * delta, float32"}};
    if (basis_->kind == "npz") r["basis"]["sha256"] = sha256_file_cached(basis_->source);
    return r;
  }
  if (layout_.container == "npy") {
    nlohmann::json blocks = nlohmann::json::array();
    for (const auto& b : layout_.blocks) blocks.push_back({{"name", b.name}, {"columns", {b.offset, b.offset + b.width}}});
    r["width"] = layout_.width;
    r["blocks"] = blocks;
  } else if (layout_.name == "diffposetalk") {
    r["keys"] = {{"exp", "expression"}, {"pose", "[:, 0:3] global rotation, [:, 3:6] jaw"}, {"shape", "shape (optional)"}};
  } else {
    r["keys"] = {{"expressions", "expression"},
                 {"poses", "[:, 66:69] jaw, [:, 69:75] left and right eye; the body joints, global_orient, betas "
                           "(SMPL-X's body shape) and trans are not used: the face alone, through FLAME"}};
  }
  r["unset_blocks"] = "zero";
  std::error_code ec;
  const std::filesystem::path abs = std::filesystem::absolute(model_path_, ec);
  r["flame_model"] = {{"path", model_path_},
                      {"abs_path", ec ? model_path_ : abs.lexically_normal().string()},
                      {"sha256", sha256_file_cached(model_path_)},
                      {"vertices", model_->vertices},
                      {"shape_directions", model_->shape_dirs},
                      {"j_regressor", model_->j_regressor_storage}};
  return r;
}

void result_params(const nlohmann::json& result, std::string& pred_params, std::string& flame_model, std::string& basis,
                   std::string& basis_channels) {
  if (!pred_params.empty() || !result.contains("pred") || !result["pred"].is_object()) return;
  const auto it = result["pred"].find("params");
  if (it == result["pred"].end() || !it->is_object() || !it->contains("layout") || !(*it)["layout"].is_string()) return;
  pred_params = (*it)["layout"].get<std::string>();
  auto where = [](const nlohmann::json& m) {
    const std::string path = m.value("path", std::string()), abs = m.value("abs_path", std::string());
    std::error_code ec;
    return (path.empty() || (!std::filesystem::exists(path, ec) && !abs.empty())) ? abs : path;
  };
  if (flame_model.empty() && it->contains("flame_model") && (*it)["flame_model"].is_object())
    flame_model = where((*it)["flame_model"]);
  if (basis.empty() && it->contains("basis") && (*it)["basis"].is_object()) {
    const nlohmann::json& b = (*it)["basis"];
    basis = where(b);
    if (basis_channels.empty() && b.value("kind", std::string()) == "npz" && b.contains("channels") && b["channels"].is_array()) {
      for (const auto& n : b["channels"])
        if (n.is_string()) basis_channels += (basis_channels.empty() ? "" : ",") + n.get<std::string>();
    }
  }
}

std::shared_ptr<const ParamPredictions> param_predictions(const std::string& spec, const std::string& flame_model,
                                                          const std::string& basis, const std::string& basis_channels) {
  if (spec.empty()) {
    if (!basis.empty()) throw OptionError("basis", "is for blendshape predictions: give " + option_ref("pred_params") + " blendshapes:ORDER");
    return nullptr;
  }
  ParamLayout layout = parse_param_layout(spec);
  if (layout.name == "blendshapes") {
    if (basis.empty())
      throw OptionError("basis", "is needed with " + option_ref("pred_params") + " " + spec.substr(0, 40) +
                                     ": the neutral mesh and one delta per channel (an .npz of meanshape and blendshape, or a "
                                     "folder of neutral.obj and <channel>.obj)");
    const std::vector<std::string> rows =
        basis_channels.empty() ? io::emotalk_channels() : io::blendshape_order(basis_channels, "basis_channels");
    return std::make_shared<const ParamPredictions>(
        std::move(layout), std::make_shared<const io::BlendshapeBasis>(io::read_blendshape_basis(basis, rows)));
  }
  if (!basis.empty()) throw OptionError("basis", "is for blendshape predictions, not " + spec);
  if (flame_model.empty())
    throw OptionError("flame_model", "is needed with " + option_ref("pred_params") + " " + spec +
                                         ": give the FLAME model file the parameters belong to (FLAME 2020 generic_model.pkl)");
  return std::make_shared<const ParamPredictions>(std::move(layout), flame_model, shared_flame_model(flame_model));
}

}  // namespace lipbench::pipeline
