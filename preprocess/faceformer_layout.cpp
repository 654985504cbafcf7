#include "core/fs_probe.hpp"
#include "core/signals.hpp"
#include "preprocess/faceformer_layout.hpp"
#include "preprocess/output_folder.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "io/audio.hpp"
#include "io/mapped_file.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;
namespace {

std::string key_str(const io::PyValue& k, const std::string& file) {
  if (k.is_str()) return k.as_str();
  if (k.is_bytes()) return k.as_bytes();
  if (k.is_int()) return std::to_string(k.as_int());
  throw FormatError(file, "unexpected dict key of type " + k.kind_name() + " (expected str)");
}

const io::PyValue::Dict& dict_of(const io::PyValue& v, const std::string& file, const std::string& what) {
  if (!v.is_dict()) throw FormatError(file, what + " is a " + v.kind_name() + ", expected a dict");
  return v.as_dict();
}

/// Names become file names: refuse anything that is not a plain, non-empty file-name part.
void check_name(const std::string& s, const std::string& file, const std::string& what) {
  if (s.empty() || s == "." || s == ".." || s.find('/') != std::string::npos || s.find('\0') != std::string::npos)
    throw FormatError(file, what + " '" + s + "' cannot be used in a file name");
}

struct NpyJob {
  std::string name;               // <subject>_<sentence>
  std::string subject;
  std::vector<int64_t> rows;      // data_verts rows, in the pickle's frame order
};

struct WavJob {
  std::string name;
  const io::NdArray* audio = nullptr;
  int sample_rate = 0;
};

/// The side files copied when present (templates.pkl is required and checked separately).
const char* const kSideFiles[] = {"templates.pkl", "masks.pkl",     "FLAME_masks.pkl", "regions.json",
                                  "splits.json",   "template.ply",  "phonemes.json",   "synth.json"};

void check_templates(const std::string& path, int64_t V) {
  io::PyValue t = io::read_pickle(path);
  const auto& d = dict_of(t, path, "templates");
  if (d.empty()) throw FormatError(path, "no templates in file");
  for (const auto& [k, v] : d) {
    const std::string subject = key_str(k, path);
    if (!v.is_array()) throw FormatError(path, "template of '" + subject + "' is a " + v.kind_name() + ", expected an ndarray");
    const io::NdArray& a = v.as_array();
    const bool ok = (a.shape.size() == 2 && a.shape[0] == V && a.shape[1] == 3) ||
                    (a.shape.size() == 1 && a.shape[0] == V * 3);
    if (!ok)
      throw FormatError(path, "template of '" + subject + "' has shape " + io::format_shape(a.shape) + ", expected (" +
                                  std::to_string(V) + ", 3) as data_verts.npy");
  }
}

}  // namespace

FaceformerSummary make_faceformer_layout(const FaceformerOptions& opt) {
  if (opt.raw.empty()) throw OptionError("raw", "no raw VOCASET folder given");
  if (opt.out.empty()) throw OptionError("out", "no output folder given");
  const fs::path raw(opt.raw);
  // "out/" must name the folder, not a place inside it (the temporary folder is "<out>.tmp-<pid>")
  fs::path out = fs::path(opt.out).lexically_normal();
  if (out.filename().empty() && out.has_parent_path()) out = out.parent_path();
  const std::string out_s = out.string();
  std::error_code ec;
  if (!fs::is_directory(raw, ec)) throw InputError(opt.raw, "no such folder (expected a raw VOCASET release)");
  const fs::path verts_path = raw / "data_verts.npy", idx_path = raw / "subj_seq_to_idx.pkl",
                 audio_path = raw / "raw_audio_fixed.pkl", tpl_path = raw / "templates.pkl";
  for (const fs::path& p : {verts_path, idx_path, audio_path, tpl_path})
    if (!is_file(p))
      throw InputError(p.string(), "missing (a raw VOCASET release has data_verts.npy, subj_seq_to_idx.pkl, "
                                   "raw_audio_fixed.pkl and templates.pkl)");

  // ---- the output folder: never replace the input ----
  {
    const fs::path craw = fs::weakly_canonical(raw, ec), cout = fs::weakly_canonical(out, ec);
    auto rel = craw.lexically_relative(cout);
    if (!craw.empty() && !cout.empty() && !rel.empty() && *rel.begin() != "..")
      throw InputError(opt.out, "is (or contains) the raw folder " + opt.raw + "; choose another output folder");
  }
  if (fs::exists(out, ec) && !fs::is_directory(out, ec) && !opt.force) throw InputError(opt.out, "exists and is not a folder");
  refuse_nonempty_output(opt.out, opt.force);

  // ---- read and check every input before writing anything ----
  const std::string vp = verts_path.string(), ip = idx_path.string(), ap = audio_path.string();
  auto mapped = io::MappedFile::open(vp);
  io::NdArray verts = io::parse_npy(mapped->data(), mapped->size(), mapped, vp);
  int64_t N = 0, V = 0;
  if (verts.shape.size() == 3 && verts.shape[2] == 3) {
    N = verts.shape[0];
    V = verts.shape[1];
  } else if (verts.shape.size() == 2 && verts.shape[1] % 3 == 0 && verts.shape[1] > 0) {
    N = verts.shape[0];
    V = verts.shape[1] / 3;
  } else {
    throw FormatError(vp, "has shape " + io::format_shape(verts.shape) + ", expected (N, V, 3)");
  }
  if (V <= 0) throw FormatError(vp, "has no vertices");
  if (!verts.is_c_float32())
    throw FormatError(vp, "expected little-endian float32 in C order (VOCASET's dtype), got " + verts.dtype.descr() +
                              (verts.fortran_order ? " in Fortran order" : ""));
  const auto* base = reinterpret_cast<const float*>(verts.bytes);
  const size_t row_floats = static_cast<size_t>(V) * 3;

  std::vector<NpyJob> npy_jobs;
  std::set<std::string> names;
  {
    io::PyValue idx = io::read_pickle(ip);
    for (const auto& [sk, sentences] : dict_of(idx, ip, "subj_seq_to_idx")) {
      const std::string subject = key_str(sk, ip);
      check_name(subject, ip, "subject");
      for (const auto& [qk, frames] : dict_of(sentences, ip, "entry of '" + subject + "'")) {
        const std::string sentence = key_str(qk, ip);
        check_name(sentence, ip, "sentence");
        NpyJob job;
        job.subject = subject;
        job.name = subject + "_" + sentence;
        for (const auto& [fk, row] : dict_of(frames, ip, "entry of '" + subject + "/" + sentence + "'")) {
          if (!row.is_int())
            throw FormatError(ip, subject + "/" + sentence + ": row index is a " + row.kind_name() + ", expected an int");
          const int64_t r = row.as_int();
          if (r < 0 || r >= N)
            throw FormatError(ip, subject + "/" + sentence + ": row " + std::to_string(r) + " is outside data_verts.npy (" +
                                      std::to_string(N) + " rows)");
          job.rows.push_back(r);
        }
        if (job.rows.empty()) throw FormatError(ip, subject + "/" + sentence + " has no frames");
        if (!names.insert(job.name).second)
          throw FormatError(ip, "two entries give the same file name '" + job.name + ".npy'");
        npy_jobs.push_back(std::move(job));
      }
    }
    if (npy_jobs.empty()) throw FormatError(ip, "no sequences listed");
  }

  io::PyValue audio = io::read_pickle(ap);
  std::vector<WavJob> wav_jobs;
  names.clear();
  for (const auto& [sk, sentences] : dict_of(audio, ap, "raw_audio")) {
    const std::string subject = key_str(sk, ap);
    check_name(subject, ap, "subject");
    for (const auto& [qk, entry] : dict_of(sentences, ap, "entry of '" + subject + "'")) {
      const std::string sentence = key_str(qk, ap);
      check_name(sentence, ap, "sentence");
      WavJob job;
      job.name = subject + "_" + sentence;
      const io::PyValue* a = entry.get("audio");
      const io::PyValue* sr = entry.get("sample_rate");
      if (!entry.is_dict() || !a || !sr)
        throw FormatError(ap, "entry '" + job.name + "' lacks 'audio' or 'sample_rate'");
      if (!a->is_array()) throw FormatError(ap, "audio of '" + job.name + "' is a " + a->kind_name() + ", expected an ndarray");
      const io::NdArray& arr = a->as_array();
      if (arr.dtype.kind != 'i' || arr.dtype.itemsize != 2)
        throw FormatError(ap, "audio of '" + job.name + "' is " + arr.dtype.descr() + ", expected int16 samples");
      if (arr.shape.size() != 1)
        throw FormatError(ap, "audio of '" + job.name + "' has shape " + io::format_shape(arr.shape) + ", expected 1-D (mono)");
      if (arr.shape[0] == 0) throw FormatError(ap, "audio of '" + job.name + "' is empty");
      if (!sr->is_int() || sr->as_int() <= 0 || sr->as_int() > 10'000'000)
        throw FormatError(ap, "sample_rate of '" + job.name + "' is not a positive integer");
      job.audio = &arr;
      job.sample_rate = static_cast<int>(sr->as_int());
      if (!names.insert(job.name).second)
        throw FormatError(ap, "two entries give the same file name '" + job.name + ".wav'");
      wav_jobs.push_back(job);
    }
  }
  check_templates(tpl_path.string(), V);

  // ---- write into <out>.tmp-<pid> ----
  TempDir tmp{fs::path(out_s + ".tmp-" + std::to_string(::getpid()))};
  create_temp_tree(tmp, {"vertices_npy", "wav"});

  FaceformerSummary sum;
  sum.out = opt.out;
  sum.vertices = V;
  Progress prog("preprocess", static_cast<int64_t>(npy_jobs.size() + wav_jobs.size()),
                opt.progress && Progress::default_enabled());
  std::set<std::string> subjects;
  std::vector<float> buf;
  for (const NpyJob& job : npy_jobs) {
    check_interrupted();
    const auto T = static_cast<int64_t>(job.rows.size());
    buf.resize(static_cast<size_t>(T) * row_floats);
    for (int64_t t = 0; t < T; ++t)
      std::copy_n(base + static_cast<size_t>(job.rows[static_cast<size_t>(t)]) * row_floats, row_floats,
                  buf.data() + static_cast<size_t>(t) * row_floats);
    for (float x : buf)
      if (!std::isfinite(x)) {
        // name the frame: find it again (rare path)
        for (int64_t t = 0; t < T; ++t)
          for (size_t c = 0; c < row_floats; ++c)
            if (!std::isfinite(buf[static_cast<size_t>(t) * row_floats + c]))
              throw FormatError(vp, "NaN/Inf in vertex data at row " + std::to_string(job.rows[static_cast<size_t>(t)]) +
                                        " (" + job.name + " frame " + std::to_string(t) + ")");
      }
    io::write_npy((tmp.path / "vertices_npy" / (job.name + ".npy")).string(), buf.data(), {T, V * 3});
    // Release the rows just read: merge them into contiguous spans first (the whole pages inside a
    // span are dropped; a page shared with a neighbour stays).
    std::vector<int64_t> rows = job.rows;
    std::sort(rows.begin(), rows.end());
    for (size_t i = 0; i < rows.size();) {
      size_t j = i + 1;
      while (j < rows.size() && rows[j] <= rows[j - 1] + 1) ++j;
      const size_t off = static_cast<size_t>(reinterpret_cast<const uint8_t*>(base) - mapped->data()) +
                         static_cast<size_t>(rows[i]) * row_floats * sizeof(float);
      const size_t len = static_cast<size_t>(rows[j - 1] - rows[i] + 1) * row_floats * sizeof(float);
      mapped->release(off, len);
      i = j;
    }
    subjects.insert(job.subject);
    ++sum.sequences;
    sum.frames += T;
    prog.tick();
  }
  buf.clear();
  buf.shrink_to_fit();

  for (const WavJob& job : wav_jobs) {
    check_interrupted();
    io::Audio a;
    a.samples = job.audio->to_float();  // int16 values (any byte order) → float
    for (float& x : a.samples) x /= 32768.0f;  // exact; write_wav_pcm16 maps back exactly
    a.sample_rate = job.sample_rate;
    sum.audio_seconds += a.duration();
    io::write_wav_pcm16((tmp.path / "wav" / (job.name + ".wav")).string(), a);
    ++sum.wavs;
    prog.tick();
  }
  prog.done();

  for (const char* name : kSideFiles) {
    const fs::path src = raw / name;
    if (!is_file(src)) continue;
    check_interrupted();
    fs::copy_file(src, tmp.path / name, fs::copy_options::overwrite_existing, ec);
    if (ec) throw IOError((tmp.path / name).string(), "cannot copy " + src.string() + ": " + ec.message());
    sum.copied.push_back(name);
  }
  sum.subjects = static_cast<int>(subjects.size());
  sum.bytes = folder_bytes(tmp.path);
  check_interrupted();

  // ---- move the folder into place ----
  move_folder_into_place(tmp, out_s, opt.force);
  return sum;
}

}  // namespace lipbench::preprocess
