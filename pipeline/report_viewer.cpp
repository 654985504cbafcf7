#include "pipeline/report_viewer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "metrics/registry.hpp"
#include "pipeline/plot_data.hpp"
#include "reports/viewer.hpp"

namespace lipbench::pipeline {
namespace {

std::string megabytes(size_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f MB", static_cast<double>(bytes) / 1e6);
  return buf;
}

/// (id, value of `metric`) of every sequence of `result` that has it.
std::vector<std::pair<std::string, double>> ranked(const nlohmann::json& result, const std::string& metric) {
  std::vector<std::pair<std::string, double>> out;
  if (metric.empty() || !result.contains("sequences") || !result["sequences"].is_array()) return out;
  for (const auto& q : result["sequences"]) {
    if (!q.is_object() || !q.contains("id") || !q["id"].is_string() || !q.contains("metrics") || !q["metrics"].is_object())
      continue;
    const auto& m = q["metrics"];
    if (m.contains(metric) && m[metric].is_number() && std::isfinite(m[metric].get<double>()))
      out.emplace_back(q["id"].get<std::string>(), m[metric].get<double>());
  }
  return out;
}

}  // namespace

std::string viewer_ranking(const nlohmann::json& result) {
  if (!ranked(result, "lip_max").empty()) return "lip_max";
  for (const auto& m : metrics::metric_table())
    if (m.better == metrics::Better::kLower && !ranked(result, m.name).empty()) return m.name;
  return "";
}

std::vector<std::string> default_viewer_sequences(const nlohmann::json& first_result, const Dataset& d,
                                                  const std::set<std::string>* only) {
  std::vector<std::pair<std::string, double>> r = ranked(first_result, viewer_ranking(first_result));
  r.erase(std::remove_if(r.begin(), r.end(),
                         [&](const auto& x) { return !d.sequences.count(x.first) || (only && !only->count(x.first)); }),
          r.end());
  if (r.empty()) return {};
  auto worst = r.begin(), best = r.begin();
  for (auto it = r.begin(); it != r.end(); ++it) {
    if (it->second > worst->second) worst = it;
    if (it->second < best->second) best = it;
  }
  std::vector<std::string> out{worst->first};
  if (best->first != worst->first) out.push_back(best->first);
  return out;
}

ViewerBlock build_viewer(const EvalRequest& e, const Dataset& d, const std::vector<std::string>& preds,
                         const std::vector<std::string>& names, const nlohmann::json& first_result,
                         const std::string& no_curve, const ViewerOptions& o, const std::set<std::string>* only) {
  ViewerBlock b;
  if (!o.on) return b;
  if (!(o.limit_mb > 0) || !std::isfinite(o.limit_mb)) throw OptionError("viewer_limit", "must be a positive number of MB");
  std::vector<std::string> ids = split_commas(o.sequences);
  for (const auto& id : ids)
    if (!d.sequences.count(id)) throw OptionError("viewer", "no sequence '" + id + "' in " + d.path);
  const bool chosen = !ids.empty();
  if (!chosen) ids = default_viewer_sequences(first_result, d, only);

  std::string why;
  const std::optional<reports::ViewerLibrary> lib = reports::load_viewer_library(o.three_dir, &why);
  if (!lib) {
    const std::string n = "no viewer in report.html: three.js is not installed (" + why +
                          "; install Debian's libjs-three, or point LIPBENCH_THREE_DIR at a three.js r111 folder)";
    b.notes.push_back(n);
    b.html = reports::viewer_note_html({"No interactive viewer: " + n.substr(n.find("three.js")) + "."});
    return b;
  }
  if (d.faces.empty() && e.mesh.empty()) {  // a mesh is needed to draw: a note, as for the plots without a lip pair
    const std::string n = "no viewer in report.html: the data has no mesh faces (pass --mesh)";
    b.notes.push_back(n);
    b.html = reports::viewer_note_html({"No interactive viewer: the data has no mesh faces (pass --mesh)."});
    return b;
  }
  if (ids.empty()) {
    const std::string n = "no viewer in report.html: the first result lists no sequence with a metric to rank by";
    b.notes.push_back(n);
    b.html = reports::viewer_note_html({"No interactive viewer: the first result lists no sequence with a metric to rank by."});
    return b;
  }

  std::vector<reports::PackedViewerSequence> packed;
  std::vector<std::array<int32_t, 3>> faces;
  for (const auto& id : ids) {
    const Sequence& s = find_sequence(d, id);
    reports::ViewerSequence v;
    v.id = id;
    v.subject = s.subject;
    v.names = {"ground truth"};
    std::vector<reports::SideBySideVideo> al;
    std::vector<std::string> kept_preds, kept_names;  // the methods in this sequence's panels
    for (size_t k = 0; k < preds.size(); ++k) {
      al.push_back(video_frames(e, d, preds[k], id, names[k]));
      if (al.back().frames_fps != al.front().frames_fps) {
        b.notes.push_back("viewer: " + names[k] + " is left out of " + id + ": its aligned rate differs from " + names[0] + "'s");
        al.pop_back();
        continue;
      }
      kept_preds.push_back(preds[k]);
      kept_names.push_back(names[k]);
    }
    int64_t T = al.front().frames;
    for (const auto& a : al) T = std::min(T, a.frames);
    const int64_t V = al.front().vertices;
    const auto n = static_cast<size_t>(T * V * 3);
    if (faces.empty()) faces = al.front().faces;
    v.fps = al.front().frames_fps;
    v.frames = T;
    v.vertices = V;
    v.tracks.emplace_back(al.front().left.begin(), al.front().left.begin() + static_cast<std::ptrdiff_t>(n));
    for (const auto& a : al) {
      v.names.push_back(a.right_label);
      v.tracks.emplace_back(a.right.begin(), a.right.begin() + static_cast<std::ptrdiff_t>(n));
    }
    auto t = d.templates.find(s.subject);
    if (t != d.templates.end() && t->second.positions.size() == static_cast<size_t>(3 * V)) v.reference = t->second.positions;
    else v.reference.assign(v.tracks[0].begin(), v.tracks[0].begin() + 3 * V);  // no template: the first frame
    if (no_curve.empty()) {
      const reports::LipDistanceCurves c = lip_distance_curves(e, d, kept_preds, kept_names, id, false);
      v.lip_gt = c.gt;
      for (const auto& m : c.methods) v.lip_methods.push_back(m.second);
    } else {
      v.curve_note = "No lip-distance curve: " + no_curve + ".";
    }
    if (!s.audio.empty() && s.sample_rate > 0) v.wav = reports::wav_bytes(s.audio, s.sample_rate);
    else {
      v.audio_note = "the data has no audio for " + id;
      b.notes.push_back("viewer: " + v.audio_note + ": it plays silently");
    }
    packed.push_back(reports::pack_viewer_sequence(v));
  }
  const std::string faces_blob = reports::pack_viewer_faces(faces);
  std::vector<size_t> sizes;
  for (const auto& p : packed) sizes.push_back(p.page_bytes());
  const auto limit = static_cast<size_t>(o.limit_mb * 1e6);
  const reports::ViewerBudget fit = reports::fit_viewer_budget(sizes, reports::base64_chars(faces_blob.size()), limit);
  std::vector<std::string> page_notes;
  for (size_t i : fit.dropped) {
    const std::string n = "viewer: " + ids[i] + " left out: its " + megabytes(sizes[i]) + " of data would take the viewer over its limit of " +
                          megabytes(limit) + " (--viewer-limit MB raises it)";
    b.notes.push_back(n);
    page_notes.push_back("Left out of the viewer: " + ids[i] + " (" + megabytes(sizes[i]) + "; the limit is " + megabytes(limit) + ").");
  }
  std::vector<reports::PackedViewerSequence> kept;
  for (size_t i : fit.kept) {
    kept.push_back(packed[i]);
    b.shown.push_back(ids[i]);
  }
  if (kept.empty()) {
    b.notes.push_back("no viewer in report.html: no requested sequence fits its limit of " + megabytes(limit));
    page_notes.insert(page_notes.begin(), "No interactive viewer: no sequence fits the size limit.");
    b.html = reports::viewer_note_html(page_notes);
    return b;
  }
  b.bytes = fit.bytes;
  std::string list;
  for (const auto& id : b.shown) list += (list.empty() ? "" : ", ") + id;
  b.notes.push_back("viewer: " + list + (chosen ? "" : " (worst and best by " + viewer_ranking(first_result) + ")") + ", " +
                    megabytes(b.bytes) + " of data (limit " + megabytes(limit) + "), three.js r" + lib->revision + " from " + lib->dir);
  b.html = reports::viewer_html(kept, faces_blob, *lib, page_notes);
  return b;
}

}  // namespace lipbench::pipeline
