#include "preprocess/pack.hpp"

#include <filesystem>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "core/progress.hpp"
#include "io/dataset_loader.hpp"
#include "io/h5store.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;

PackSummary pack_dataset(const PackOptions& opt) {
  if (opt.data.empty()) throw OptionError("data", "no dataset given");
  if (opt.out.empty()) throw OptionError("out", "no output file given");
  std::error_code ec;
  if (fs::exists(opt.out, ec)) {
    if (fs::is_directory(opt.out, ec)) throw InputError(opt.out, "is a folder; give the .h5 file to write");
    if (fs::equivalent(opt.out, opt.data, ec)) throw InputError(opt.out, "is the input dataset itself");
    if (!opt.force) throw InputError(opt.out, "exists (use " + option_ref("force") + " to replace it)");
  }
  io::LoadOptions lo;
  lo.data_fps = opt.data_fps;
  lo.subject = opt.subject;
  lo.load_audio = true;
  lo.load_regions = true;
  Dataset d = io::load_dataset(opt.data, lo);

  PackSummary sum;
  sum.out = opt.out;
  sum.layout = d.layout;
  sum.fps = d.fps;

  // The store names every sequence "<subject>_<sentence>": rename the others (external layout)
  // and their split entries, so that what eval sees in the .h5 is what the summary says.
  std::map<std::string, std::string> renamed;
  std::map<std::string, Sequence> seqs;
  for (auto& [id, s] : d.sequences) {
    std::string key = s.subject + "_" + s.sentence;
    if (key != id) renamed[id] = key;
    s.id = key;
    if (!seqs.emplace(key, std::move(s)).second)
      throw InputError(opt.data, "two sequences would both be stored as '" + key + "'");
  }
  d.sequences = std::move(seqs);
  for (auto& [name, ids] : d.splits) {
    std::set<std::string> out;
    for (const auto& id : ids) {
      auto it = renamed.find(id);
      out.insert(it == renamed.end() ? id : it->second);
    }
    ids = std::move(out);
  }
  sum.renamed = static_cast<int>(renamed.size());

  std::set<std::string> subjects;
  for (const auto& [id, s] : d.sequences) {
    subjects.insert(s.subject);
    sum.frames += s.vertices.frames;
    sum.vertices = s.vertices.vertices;
    if (!s.audio.empty()) {
      ++sum.sequences_with_audio;
      if (s.sample_rate > 0) sum.audio_seconds += static_cast<double>(s.audio.size()) / s.sample_rate;
    }
  }
  sum.subjects = static_cast<int>(subjects.size());
  sum.sequences = static_cast<int>(d.sequences.size());
  sum.templates = static_cast<int>(d.templates.size());
  for (const auto& [name, r] : d.regions) sum.regions.push_back(name);
  sum.lip_pair = d.lip_pair.has_value();
  sum.faces = static_cast<int64_t>(d.faces.size());
  for (const auto& [name, ids] : d.splits) {
    int n = 0;
    for (const auto& id : ids) n += d.sequences.count(id) ? 1 : 0;
    sum.splits[name] = n;
  }

  Progress prog("pack", sum.sequences, opt.progress && Progress::default_enabled());
  io::StoreWriteOptions wo;
  wo.source = d.layout + ":" + opt.data;
  wo.compression = opt.compression;
  wo.on_sequence = [&prog](const Sequence& s) {
    s.vertices.release_pages();  // keep the resident set small over a memory-mapped data_verts.npy
    prog.tick();
  };
  io::write_store(opt.out, d, wo);
  prog.done();
  sum.bytes = static_cast<uint64_t>(fs::file_size(opt.out, ec));
  return sum;
}

std::string PackSummary::text() const {
  std::ostringstream s;
  s << "wrote " << out << " (" << static_cast<double>(bytes) / 1e6 << " MB) from the " << layout << " layout\n";
  s << "  " << subjects << " subjects, " << sequences << " sequences, " << frames << " frames at " << fps
    << " fps, V = " << vertices << "\n";
  s << "  audio: " << sequences_with_audio << " sequences, " << audio_seconds << " s\n";
  s << "  templates: " << templates << ", faces: " << faces << ", regions: ";
  if (regions.empty()) s << "none";
  for (size_t i = 0; i < regions.size(); ++i) s << (i ? ", " : "") << regions[i];
  s << (lip_pair ? " (+ lip pair)" : "") << "\n";
  s << "  splits: ";
  if (splits.empty()) s << "none";
  bool first = true;
  for (const auto& [name, n] : splits) {
    s << (first ? "" : ", ") << name << " " << n;
    first = false;
  }
  s << "\n";
  if (renamed > 0) s << "  note: " << renamed << " sequence ids renamed to <subject>_<sentence>\n";
  return s.str();
}

}  // namespace lipbench::preprocess
