// `lipbench eval`: scores a method's predictions against a dataset's ground truth with every
// metric dialect of METRICS.md, and writes the result JSON / CSV / Markdown.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <set>
#include <thread>

#include "cli/commands.hpp"
#include "cli/eval.hpp"
#include "cli/plot.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/sha256.hpp"
#include "io/dataset.hpp"
#include "io/mesh.hpp"
#include "io/pickle.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "metrics/lip_distance.hpp"
#include "reports/evaluation.hpp"
#include "reports/tables.hpp"

namespace lipbench::cli {
namespace {




std::pair<int64_t, int64_t> parse_pair(const std::string& s, const std::string& flag) {
  auto parts = split_commas(s);
  try {
    size_t a = 0, b = 0;
    if (parts.size() == 2) {
      long long u = std::stoll(parts[0], &a), l = std::stoll(parts[1], &b);
      if (a == parts[0].size() && b == parts[1].size() && u >= 0 && l >= 0) return {u, l};
    }
  } catch (const std::exception&) {
  }
  throw InputError(flag, "expected two non-negative integers 'U,L', got '" + s + "'");
}

/// A short manifest hash of the ground truth: the files that were read, with sizes (hashing the
/// GB-sized vertex data would dominate eval's run time). Documented in docs/CLI.md.
std::string data_manifest_sha256(const Dataset& d, const std::vector<std::string>& ids) {
  namespace fs = std::filesystem;
  std::set<std::string> files;
  for (const auto& id : ids) files.insert(d.sequences.at(id).source);
  if (!d.regions_source.empty()) files.insert(d.regions_source);
  Sha256 h;
  for (const auto& f : files) {
    std::error_code ec;
    auto size = fs::file_size(f, ec);
    std::string line = fs::path(f).filename().string() + " " + std::to_string(ec ? 0 : size) + "\n";
    h.update(line.data(), line.size());
  }
  for (const auto& id : ids) {
    std::string line = id + " " + std::to_string(d.sequences.at(id).vertices.frames) + "\n";
    h.update(line.data(), line.size());
  }
  return h.hex();
}

}  // namespace

LipSource resolve_lip_source(const EvalArgs& a, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V) {
  LipSource out;
  if (!a.landmarks.empty()) {
    std::vector<std::array<int32_t, 3>> faces = d.faces;
    std::string mesh_src = d.path;
    if (!a.mesh.empty()) {
      faces = io::read_mesh(a.mesh).faces;
      mesh_src = a.mesh;
    }
    if (faces.empty()) throw InputError(a.landmarks, "barycentric landmarks need the mesh faces: pass --mesh");
    io::PyValue emb = io::read_pickle(a.landmarks);
    const io::PyValue* fi = emb.get("lmk_face_idx");
    const io::PyValue* bc = emb.get("lmk_b_coords");
    if (!fi || !bc || !fi->is_array() || !bc->is_array())
      throw FormatError(a.landmarks, "expected a dict with arrays 'lmk_face_idx' and 'lmk_b_coords'");
    std::vector<int64_t> face_idx = fi->as_array().to_int64();
    std::vector<double> bary = bc->as_array().to_double();
    std::vector<metrics::Landmark> lm;
    try {
      lm = metrics::landmarks_from_embedding(faces, face_idx, bary);
    } catch (const Error& e) {
      throw InputError(a.landmarks, e.reason());
    }
    auto [u, l] = parse_pair(a.landmark_ids, "--landmark-ids");
    try {
      out.landmarks = metrics::imitator_lip_landmarks(lm, static_cast<int>(u), static_cast<int>(l));
      metrics::check_landmark(out.landmarks->first, V, "upper lip landmark");
      metrics::check_landmark(out.landmarks->second, V, "lower lip landmark");
    } catch (const Error& e) {
      throw InputError(a.landmarks, e.reason());
    }
    out.provenance = {{"kind", "barycentric_landmarks"}, {"upper", u}, {"lower", l}, {"source", a.landmarks},
                       {"mesh", mesh_src}};
  } else {
    LipPair lp;
    std::string src;
    if (!a.lip_pair.empty()) {
      auto [u, l] = parse_pair(a.lip_pair, "--lip-pair");
      lp = {static_cast<int32_t>(u), static_cast<int32_t>(l)};
      src = "--lip-pair";
    } else if (regions_pair) {
      lp = *regions_pair;
      src = regions_source;
    } else if (V == 5023) {
      lp = {metrics::kFlameUpperLipVertex, metrics::kFlameLowerLipVertex};
      src = "FLAME default (3533/3509)";
    } else {
      throw InputError(a.data, "no lip pair: the mesh has " + std::to_string(V) +
                                   " vertices (not FLAME's 5023) and the regions file has no lip_pair; pass --lip-pair U,L");
    }
    if (lp.upper >= V || lp.lower >= V)
      throw InputError(src, "lip pair " + std::to_string(lp.upper) + "," + std::to_string(lp.lower) +
                                " outside [0, " + std::to_string(V) + ")");
    out.pair = lp;
    out.provenance = {{"kind", "vertex_pair"}, {"upper", lp.upper}, {"lower", lp.lower}, {"source", src}};
  }
  return out;
}

EvalRun evaluate_predictions(const EvalArgs& a) {
  io::LoadOptions lo;
  lo.data_fps = a.data_fps;
  lo.subject = a.subject;
  lo.verify_finite = false;  // the scorer checks the frames it uses (reports/evaluation.cpp)
  Dataset d = io::load_dataset(a.data, lo);
  const int64_t V = d.sequences.empty() ? 0 : d.sequences.begin()->second.vertices.vertices;
  if (!a.quiet)
    std::fprintf(stderr, "data: %s (%s layout, %zu sequences, %lld vertices, %g fps)\n", a.data.c_str(),
                 d.layout.c_str(), d.sequences.size(), static_cast<long long>(V), d.fps);

  std::vector<std::string> names = metrics::parse_metric_list(a.metrics);
  const bool all = a.metrics == "all";
  auto needs = [&](const std::string& region) {
    return std::any_of(names.begin(), names.end(),
                       [&](const std::string& n) { return metrics::metric_info(n).region == region; });
  };

  // ---- regions ----
  io::RegionSet rs;
  if (!a.regions.empty()) {
    rs = io::read_regions(a.regions, V);
  } else if (!d.regions.empty()) {
    rs.regions = d.regions;
    rs.lip_pair = d.lip_pair;
    rs.source = d.regions_source;
    io::check_regions(rs, V);
  } else if (needs("lips") || needs("upper_face")) {
    throw InputError(a.data, "no regions file found beside the data (regions.json, masks.pkl); pass --regions "
                             "FLAME_masks.pkl|regions.json|index file");
  }
  reports::Provenance prov;
  std::optional<Region> lips, upper;
  if (needs("lips")) {
    lips = rs.at(a.lips_region);
    prov.regions["lips"] = reports::region_json(*lips);
  }
  if (needs("upper_face")) {
    std::vector<std::string> parts = split_commas(a.upper_face);
    bool have = std::all_of(parts.begin(), parts.end(), [&](const std::string& p) { return rs.regions.count(p) > 0; });
    if (have) {
      upper = io::region_union(rs, parts);
      prov.regions["upper_face"] = reports::region_json(*upper);
    } else if (all) {
      std::fprintf(stderr, "warning: no upper-face regions '%s' in %s; FDD metrics skipped (use --upper-face)\n",
                   a.upper_face.c_str(), rs.source.c_str());
      names.erase(std::remove_if(names.begin(), names.end(),
                                 [](const std::string& n) { return metrics::metric_info(n).region == "upper_face"; }),
                  names.end());
    } else {
      upper = io::region_union(rs, parts);  // throws naming the missing region
    }
  }
  for (const auto& n : names) {
    const auto& r = metrics::metric_info(n).region;
    if (r == "lips" || r == "upper_face") prov.metric_region[n] = r;
  }

  // ---- lip distance source ----
  metrics::ScoreSettings settings;
  settings.metrics = names;
  if (lips) settings.lips = &lips->indices;
  if (upper) settings.upper_face = &upper->indices;
  if (needs("lip_pair")) {
    LipSource ls = resolve_lip_source(a, d, rs.lip_pair, rs.source, V);
    settings.lip_pair = ls.pair;
    settings.lip_landmarks = ls.landmarks;
    prov.lip_source = std::move(ls.provenance);
  }

  // ---- predictions ----
  io::PredictionSet ps = io::scan_predictions(a.pred);
  std::vector<io::PredictionFile> chosen = io::select_predictions(ps, a.condition);
  std::set<std::string> in_split;
  if (!a.split.empty())
    for (const auto& id : io::split_ids(d, a.split)) in_split.insert(id);
  std::vector<io::PredictionFile> scored;
  int outside_split = 0;
  for (const auto& f : chosen) {
    if (!d.sequences.count(f.id)) {
      throw InputError(f.path == ps.path ? ps.path + ":" + f.id : f.path,
                       "prediction '" + f.id + "' has no ground truth in " + a.data);
    }
    if (!a.split.empty() && !in_split.count(f.id)) {
      ++outside_split;
      continue;
    }
    scored.push_back(f);
  }
  if (scored.empty())
    throw InputError(a.pred, a.split.empty() ? "no predictions to score"
                                             : "no prediction belongs to split '" + a.split + "'");
  if (outside_split > 0 && !a.quiet)
    std::fprintf(stderr, "note: %d predictions outside split '%s' ignored\n", outside_split, a.split.c_str());
  if (!a.split.empty()) {
    std::vector<std::string> missing;
    std::set<std::string> have;
    for (const auto& f : scored) have.insert(f.id);
    for (const auto& id : in_split)
      if (!have.count(id)) missing.push_back(id);
    if (!missing.empty()) {
      std::string list;
      for (size_t i = 0; i < missing.size(); ++i) list += (i ? ", " : "") + missing[i];
      std::fprintf(stderr, "warning: %zu ground-truth sequences of split '%s' have no prediction: %s\n",
                   missing.size(), a.split.c_str(), list.c_str());
    }
  }

  std::vector<reports::EvalItem> items;
  std::vector<std::string> ids;
  for (const auto& f : scored) {
    const Sequence& s = d.sequences.at(f.id);
    reports::EvalItem it;
    it.id = f.id;
    it.subject = s.subject;
    it.gt = s.vertices;
    it.gt_source = s.source;
    it.pred_source = f.path;
    auto t = d.templates.find(s.subject);
    it.template_positions = t != d.templates.end() ? t->second.positions.data() : nullptr;
    // Not scanned at load: the scorer copies the frames out and checks them (reports/evaluation.cpp).
    it.load_pred = [&ps, f, V] { return io::load_prediction(ps, f, V, /*scan_finite=*/false); };
    if (needs("upper_face") && it.template_positions == nullptr && upper)
      throw InputError(a.data, "FDD needs the template of subject '" + s.subject + "' (templates.pkl / template mesh)");
    items.push_back(std::move(it));
    ids.push_back(f.id);
  }

  reports::EvalOptions eo;
  eo.gt_fps = d.fps;
  eo.pred_fps = a.pred_fps;
  eo.threads = a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  eo.progress = !a.quiet;
  reports::EvalOutcome out = reports::evaluate(items, settings, eo);
  for (const auto& w : out.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());

  prov.command = g_command_line;
  prov.data = {{"path", a.data}, {"layout", d.layout}, {"fps", d.fps}, {"sha256", data_manifest_sha256(d, ids)},
               {"sha256_of", "manifest: file names + sizes + sequence ids + frame counts"}};
  prov.pred = {{"path", a.pred}, {"fps", a.pred_fps}, {"condition", a.condition.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.condition)},
               {"kind", ps.kind}};
  if (!a.split.empty()) prov.data["split"] = a.split;
  EvalRun run;
  run.json = reports::result_json(out, prov);
  run.method = std::filesystem::path(a.pred).filename().string();
  if (run.method.empty()) run.method = std::filesystem::path(a.pred).parent_path().filename().string();
  run.outcome = std::move(out);
  return run;
}

namespace {

void run_eval(const EvalArgs& a) {
  EvalRun run = evaluate_predictions(a);
  const reports::EvalOutcome& out = run.outcome;
  const nlohmann::json& j = run.json;
  const std::string& method = run.method;

  // Everything is computed before anything is written; the result files are written to temporary
  // files and renamed together, so a full disk, a read-only folder or a signal while writing
  // leaves every destination as it was (not a new JSON beside an old CSV).
  std::vector<std::unique_ptr<AtomicFile>> files;
  auto write = [&files](const std::string& path, const std::string& content) {
    files.push_back(std::make_unique<AtomicFile>(path));
    files.back()->write(content);
  };
  if (!a.json.empty()) write(a.json, j.dump(2) + "\n");
  if (!a.csv.empty()) write(a.csv, reports::sequences_csv(out));
  if (!a.markdown.empty()) write(a.markdown, reports::summary_markdown({{method, out.summary}}, out.metrics));
  std::vector<AtomicFile*> all;
  for (const auto& f : files) all.push_back(f.get());
  commit_together(all);
  std::printf("%zu sequences, %s\n%s", out.sequences.size(), out.alignment_policy.c_str(),
              reports::summary_text(out).c_str());
}

}  // namespace

void add_eval(CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  auto* c = app.add_subcommand("eval", "Score predictions against ground truth with every metric dialect (METRICS.md)");
  c->add_option("--data", a->data, "Ground truth: raw VOCASET folder, FaceFormer-layout folder, external-sequence folder or lipbench .h5")->required();
  c->add_option("--pred", a->pred, "Predictions: folder of <subject>_<sentence>[_condition_<name>].npy, or a .h5 store")->required();
  c->add_option("--regions", a->regions, "Region file: FLAME_masks.pkl, regions.json or an index file (default: the data's own)");
  c->add_option("--lip-pair", a->lip_pair, "Upper,lower lip vertex for the lip distance (default: regions file's lip_pair, else FLAME 3533,3509)");
  c->add_option("--landmarks", a->landmarks, "FLAME static landmark embedding pickle (lmk_face_idx, lmk_b_coords): lip distance from barycentric landmarks");
  c->add_option("--mesh", a->mesh, "Mesh with the faces the landmark embedding refers to (default: the data's template mesh)");
  c->add_option("--landmark-ids", a->landmark_ids, "Upper,lower landmark indices into the embedding")->capture_default_str();
  c->add_option("--metrics", a->metrics, "all, or a comma list of: lip_sync, lip_max, l2_lip, l2_lip_imitator, l2_face, lve_codetalker, lve_meshtalk, fdd_codetalker, fdd_abs, mve, velocity_error")->capture_default_str();
  c->add_option("--split", a->split, "Score only this split's sequences (train|val|test|custom from splits.json)");
  c->add_option("--condition", a->condition, "Which _condition_<name> file to use when a sequence has several");
  c->add_option("--data-fps", a->data_fps, "Ground-truth frame rate (default: the layout's, 60 for VOCASET; required for external sequences)");
  c->add_option("--pred-fps", a->pred_fps, "Prediction frame rate")->capture_default_str();
  c->add_option("--upper-face", a->upper_face, "Regions whose union is FDD's upper face")->capture_default_str();
  c->add_option("--lips-region", a->lips_region, "Name of the lip region in the regions file")->capture_default_str();
  c->add_option("--subject", a->subject, "Subject name of an external-sequence folder (default: the folder's name)");
  c->add_option("--threads", a->threads, "Worker threads (default: all cores); results are identical for any count");
  c->add_option("--json", a->json, "Write the result JSON here");
  c->add_option("--csv", a->csv, "Write one CSV row per sequence plus a summary row here");
  c->add_option("--markdown", a->markdown, "Write the summary table (Markdown) here");
  c->add_flag("--quiet", a->quiet, "No progress or notes on stderr");
  c->callback([a] { run_eval(*a); });
}

std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data) {
  std::vector<std::string> ids;
  try {
    ids = io::split_ids(d, split);
  } catch (const InputError& e) {
    throw InputError("--split", e.what());
  }
  if (ids.empty()) throw InputError("--split", "split '" + split + "' of " + data + " has no sequences");
  return ids;
}

}  // namespace lipbench::cli
