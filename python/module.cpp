// The Python module `lipbench` (docs/PYTHON.md): eval / score / Scorer over the same pipeline and
// metrics code as the `lipbench` executable, Imitator inference and the file readers. Errors are
// lipbench's typed errors turned into the exception classes of lipbench/__init__.py; long calls
// release the GIL and turn Ctrl-C into KeyboardInterrupt.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sched.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/signals.hpp"
#include "core/version.hpp"
#include "io/mesh.hpp"
#include "io/regions.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/registry.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge.hpp"
#include "pipeline/shard.hpp"
#include "pipeline/prediction_checks.hpp"
#include "python/arrays.hpp"
#include "python/extras.hpp"
#include "python/keywords.hpp"
#include "metrics/scoring_engine.hpp"
#include "reports/result_json.hpp"
#include "runner/imitator.hpp"

namespace lipbench::python {
namespace {

// ---- errors ----------------------------------------------------------------------------------
// The classes live in lipbench/__init__.py (they need multiple inheritance from ValueError /
// OSError, simplest in Python) and are handed over once at import; held for the process's life.
struct ErrorClasses {
  PyObject* error = nullptr;
  PyObject* input = nullptr;
  PyObject* format = nullptr;
  PyObject* io = nullptr;
  PyObject* not_found = nullptr;
  PyObject* unsupported = nullptr;
} g_errors;

void set_error_classes(py::object error, py::object input, py::object format, py::object io, py::object not_found,
                       py::object unsupported) {
  for (PyObject** slot : {&g_errors.error, &g_errors.input, &g_errors.format, &g_errors.io, &g_errors.not_found,
                          &g_errors.unsupported})
    Py_XDECREF(*slot);
  g_errors = {error.release().ptr(), input.release().ptr(),     format.release().ptr(),
              io.release().ptr(),    not_found.release().ptr(), unsupported.release().ptr()};
}

/// Raises `cls` with the error's one line, its CLI flags written as `call`'s keyword arguments
/// (python/keywords.hpp); `file` and `reason` are its parts, translated alike.
void raise(PyObject* cls, const Error& e, std::optional<Call> call) {
  // The tables of python/keywords.cpp are written in the CLI's flags, which python_message
  // rewrites with their values; an option the library names is first written as that flag.
  const OptionSpelling as_flag = cli_flag_spelling;
  std::string file = e.file_text(as_flag), reason = e.reason_text(as_flag), message = e.what();
  if (message == e.text({})) message = e.text(as_flag);
  if (call) {
    const std::string composed = file.empty() ? reason : file + ": " + reason;
    const std::string f = python_name(*call, file), r = python_message(*call, reason);
    message = composed == message ? (f.empty() ? r : f + ": " + r) : python_message(*call, message);
    file = f;
    reason = r;
  }
  if (!cls) {  // the package's __init__ did not run (the extension imported alone)
    PyErr_SetString(PyExc_RuntimeError, message.c_str());
    return;
  }
  py::object exc = py::reinterpret_borrow<py::object>(cls)(message);
  exc.attr("file") = file;
  exc.attr("reason") = reason;
  if (cls == g_errors.not_found) exc.attr("errno") = ENOENT;  // as open() would set it; str(e) stays the message
  PyErr_SetObject(cls, exc.ptr());
}

/// lipbench's C++ error types → the classes of lipbench/__init__.py (docs/PYTHON.md, "Errors").
void raise_error(const std::exception_ptr& p, std::optional<Call> call) {
  try {
    std::rethrow_exception(p);
  } catch (const Interrupted&) {
    clear_interrupt();
    PyErr_SetNone(PyExc_KeyboardInterrupt);
  } catch (const IOError& e) {
    raise(g_errors.io, e, call);
  } catch (const NotFoundError& e) {
    raise(g_errors.not_found, e, call);
  } catch (const UnsupportedFormatError& e) {
    raise(g_errors.unsupported, e, call);
  } catch (const FormatError& e) {
    raise(g_errors.format, e, call);
  } catch (const InputError& e) {
    raise(g_errors.input, e, call);
  } catch (const Error& e) {
    raise(g_errors.error, e, call);
  }
}

void translate(std::exception_ptr p) {
  try {
    if (p) std::rethrow_exception(p);
  } catch (const CallError& c) {
    raise_error(c.inner, c.call);
  } catch (const Error&) {  // raised outside a tagged call: the message as the CLI writes it
    raise_error(std::current_exception(), std::nullopt);
  }
}

/// A binding of `f` whose lipbench errors name the keyword arguments of `C`.
template <Call C, class R, class... A>
auto keyworded(R (*f)(A...)) {
  return [f](A... a) -> R { return in_call(C, [&]() -> R { return f(std::move(a)...); }); };
}

// ---- eval ----------------------------------------------------------------------------------------
std::string comma_list(const py::object& o, const std::string& flag) {
  if (o.is_none()) return "";
  if (py::isinstance<py::str>(o)) return o.cast<std::string>();
  std::string out;
  try {
    for (py::handle h : o) out += (out.empty() ? "" : ",") + py::str(h).cast<std::string>();
  } catch (py::error_already_set&) {
    throw InputError(flag, "expected a string or a list");
  }
  return out;
}

std::string path_text(const py::object& o) {
  if (o.is_none()) return "";
  return py::str(py::module_::import("os").attr("fspath")(o)).cast<std::string>();
}

py::object eval(py::object data, py::object pred, py::object split, py::object regions, py::object metrics,
                py::object lip_pair, std::optional<double> pred_fps, std::optional<double> data_fps,
                py::object condition, py::object landmarks, py::object mesh, std::string pred_units,
                bool pred_offsets, bool sanity_checks, bool require_complete, int threads, py::object subject,
                py::object protocol, std::optional<int64_t> sample, py::object sample_metrics, std::string sample_naming,
                py::object pred_resample, bool protocol_force, py::object shard, py::object pred_params,
                py::object flame_model, py::object basis, py::object basis_channels) {
  pipeline::EvalRequest r;
  r.data = path_text(data);
  r.pred = path_text(pred);
  r.split = split.is_none() ? "" : split.cast<std::string>();
  r.regions = path_text(regions);
  if (!metrics.is_none()) r.metrics = comma_list(metrics, "metrics");
  r.lip_pair = comma_list(lip_pair, "lip_pair");
  if (pred_fps) {
    r.pred_fps = *pred_fps;
    r.pred_fps_given = true;
  }
  if (data_fps) r.data_fps = *data_fps;
  r.condition = condition.is_none() ? "" : py::str(condition).cast<std::string>();
  r.landmarks = path_text(landmarks);
  r.mesh = path_text(mesh);
  r.pred_units = pred_units;
  r.pred_offsets = pred_offsets;
  r.no_sanity_checks = !sanity_checks;
  r.require_complete = require_complete;
  r.threads = threads;
  r.subject = subject.is_none() ? "" : subject.cast<std::string>();
  r.protocol = protocol.is_none() ? "" : protocol.cast<std::string>();
  if (sample) {
    if (*sample < 0) throw InputError("sample", "must be a sample number (0, 1, 2, ...), not " + std::to_string(*sample));
    r.sample = *sample;
  }
  r.sample_metrics = comma_list(sample_metrics, "sample_metrics");
  r.sample_naming = sample_naming;
  r.pred_resample = pred_resample.is_none() ? "" : pred_resample.cast<std::string>();
  r.protocol_force = protocol_force;
  if (!shard.is_none()) r.shard = pipeline::parse_shard(py::str(shard).cast<std::string>(), "shard");
  r.pred_params = pred_params.is_none() ? "" : pred_params.cast<std::string>();
  r.flame_model = path_text(flame_model);
  r.pred_basis = path_text(basis);
  r.pred_basis_channels = basis_channels.is_none() ? "" : comma_list(basis_channels, "basis_channels");
  r.progress = false;
  r.command_line = "lipbench.eval(data=" + r.data + ", pred=" + r.pred + ")";
  pipeline::EvalRun run = run_released([&] { return pipeline::evaluate_predictions(r); });
  return to_python(run.json);
}

/// lipbench.merge(results, json=None): shard results (dicts as eval returns them, or paths of
/// their JSON files) into the unsharded result (pipeline/merge.hpp); written to `json` when given.
py::object merge_shards(py::list results, py::object json_path) {
  std::vector<pipeline::MergeInput> inputs;
  py::object dumps = py::module_::import("json").attr("dumps");
  for (size_t i = 0; i < results.size(); ++i) {
    py::object o = results[i];
    if (py::isinstance<py::dict>(o)) {
      const std::string name = "results[" + std::to_string(i) + "]";
      inputs.push_back({name, nlohmann::json::parse(dumps(o).cast<std::string>())});
    } else {
      const std::string path = path_text(o);
      inputs.push_back(pipeline::read_merge_inputs({path}).front());
    }
  }
  pipeline::MergeOutcome m = pipeline::merge_results(inputs, "lipbench.merge(" + std::to_string(inputs.size()) + " results)");
  if (!json_path.is_none()) write_file_atomic(path_text(json_path), m.json.dump(2) + "\n");
  return to_python(m.json);
}

// ---- score / Scorer ------------------------------------------------------------------------------
/// What score() and Scorer share: the settings, the regions and lip pair they point into, and
/// the provenance the result JSON records. Built for the V of the first sequence.
struct ScoreSetup {
  int64_t vertices = 0;
  std::vector<std::string> names;
  std::optional<Region> lips, upper;
  std::optional<Template> tmpl;
  metrics::ScoreSettings settings;
  reports::Provenance prov;
  double gt_fps = 30, pred_fps = 30;
  pipeline::PredictionConventions conventions;
};

struct ScoreArgs {
  py::object templ, regions, metrics, lip_pair;
  py::object landmarks, faces, landmark_ids;  ///< barycentric lip landmarks (docs/PYTHON.md)
  double gt_fps = 30, pred_fps = 30;
  bool sanity_checks = true;
  std::string pred_units = "m";  ///< "m", "cm" or "mm", as eval's pred_units=
  bool pred_offsets = false;     ///< the predictions are offsets from the template
  std::string lips_region = "lips";
  std::vector<std::string> upper_face{"forehead", "eye_region"};
};

bool is_path(const py::object& o) { return py::isinstance<py::str>(o) || py::hasattr(o, "__fspath__"); }

/// The (upper, lower) lip landmarks of score(landmarks=, faces=, landmark_ids=), built as
/// `eval --landmarks PKL --mesh M --landmark-ids U,L` builds them (pipeline::resolve_lip_source):
/// `landmarks` is FLAME's static embedding pickle or a mapping with its arrays lmk_face_idx (L,)
/// and lmk_b_coords (L, 3); `faces` an (F, 3) index array or a mesh file.
std::pair<metrics::Landmark, metrics::Landmark> lip_landmarks_from(const ScoreArgs& a, int64_t V, nlohmann::json& source) {
  std::string src = "landmarks";
  pipeline::LandmarkEmbedding emb;
  std::vector<int64_t>& face_idx = emb.face_idx;
  std::vector<double>& bary = emb.bary;
  if (is_path(a.landmarks)) {
    src = path_text(a.landmarks);
    emb = pipeline::read_landmark_embedding(src);
  } else {
    py::object fi, bc;
    try {
      fi = a.landmarks["lmk_face_idx"];
      bc = a.landmarks["lmk_b_coords"];
    } catch (py::error_already_set&) {
      throw InputError("landmarks", "expected a path to the embedding pickle or a dict with 'lmk_face_idx' and 'lmk_b_coords'");
    }
    face_idx = index_list(py::module_::import("numpy").attr("ravel")(fi), "landmarks['lmk_face_idx']");
    py::array b = py::module_::import("numpy").attr("asarray")(bc);
    if (b.dtype().kind() != 'f' && b.dtype().kind() != 'i' && b.dtype().kind() != 'u')
      throw InputError("landmarks['lmk_b_coords']", "expected numbers");
    auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(b);
    if (!d) throw py::error_already_set();
    bary.assign(d.data(), d.data() + d.size());
  }
  if (a.faces.is_none())
    throw InputError("faces", "barycentric landmarks need the mesh faces: pass faces= (an (F, 3) index array or a mesh file)");
  std::vector<std::array<int32_t, 3>> faces;
  std::string mesh_src = "faces";
  if (is_path(a.faces)) {
    mesh_src = path_text(a.faces);
    faces = io::read_mesh(mesh_src).faces;
    if (faces.empty()) throw InputError(mesh_src, "the mesh has no faces");
  } else {
    py::array f = py::module_::import("numpy").attr("asarray")(a.faces);
    if (f.ndim() != 2 || f.shape(1) != 3) throw InputError("faces", "expected an (F, 3) index array");
    std::vector<int64_t> flat = index_list(py::module_::import("numpy").attr("ravel")(f), "faces");
    faces.resize(flat.size() / 3);
    for (size_t i = 0; i < flat.size(); ++i) {
      if (flat[i] < 0 || flat[i] > INT32_MAX)  // the landmarks' own vertices are checked against V below
        throw InputError("faces", "face " + std::to_string(i / 3) + " has vertex index " + std::to_string(flat[i]));
      faces[i / 3][i % 3] = static_cast<int32_t>(flat[i]);
    }
  }
  int64_t u = metrics::kImitatorUpperLipLandmark, l = metrics::kImitatorLowerLipLandmark;
  if (!a.landmark_ids.is_none()) {
    std::vector<int64_t> ids = index_list(py::module_::import("numpy").attr("asarray")(a.landmark_ids), "landmark_ids");
    if (ids.size() != 2) throw InputError("landmark_ids", "expected (upper, lower)");
    u = ids[0];
    l = ids[1];
  }
  const std::pair<metrics::Landmark, metrics::Landmark> out = pipeline::lip_landmarks_of(faces, emb, u, l, V, src);
  source = {{"kind", "barycentric_landmarks"}, {"upper", u}, {"lower", l}, {"source", src}, {"mesh", mesh_src}};
  return out;
}

/// `per_sequence_template`: a template comes with each sequence (Scorer.add(template=...)), so
/// metrics=None includes FDD without a shared one.
std::unique_ptr<ScoreSetup> make_setup(const ScoreArgs& a, int64_t V, bool per_sequence_template = false) {
  auto s = std::make_unique<ScoreSetup>();
  s->vertices = V;
  s->gt_fps = a.gt_fps;
  s->pred_fps = a.pred_fps;
  s->conventions.fps = a.pred_fps;
  s->conventions.fps_given = true;
  s->conventions.checks = a.sanity_checks;
  s->conventions.units = a.pred_units;
  if (a.pred_units == "m") s->conventions.to_metres = 1.0;
  else if (a.pred_units == "cm") s->conventions.to_metres = 0.01;
  else if (a.pred_units == "mm") s->conventions.to_metres = 0.001;
  else throw InputError("pred_units", "expected \"m\", \"cm\" or \"mm\", got '" + a.pred_units + "'");
  s->conventions.offsets = a.pred_offsets;
  if (!a.templ.is_none()) s->tmpl = template_from(a.templ, V, "template");

  io::RegionSet rs;
  rs.source = "regions";
  if (!a.regions.is_none()) {
    if (!py::isinstance<py::dict>(a.regions)) throw InputError("regions", "expected a dict name → index array");
    for (auto [k, v] : py::reinterpret_borrow<py::dict>(a.regions)) {
      const std::string name = py::str(k).cast<std::string>();
      rs.regions[name] = Region::from_indices(name, index_list(v, "regions['" + name + "']"), "regions");
    }
    io::check_regions(rs, V);
  }
  const bool have_upper = std::all_of(a.upper_face.begin(), a.upper_face.end(),
                                      [&](const std::string& n) { return rs.regions.count(n) > 0; });
  const bool default_pair = a.lip_pair.is_none();
  std::optional<LipPair> pair;
  std::string pair_source;
  if (!default_pair) {
    std::vector<int64_t> p = index_list(py::module_::import("numpy").attr("asarray")(a.lip_pair), "lip_pair");
    if (p.size() != 2) throw InputError("lip_pair", "expected (upper, lower)");
    if (p[0] < 0 || p[1] < 0 || p[0] >= V || p[1] >= V)
      throw InputError("lip_pair", "lip pair " + std::to_string(p[0]) + "," + std::to_string(p[1]) + " outside [0, " +
                                       std::to_string(V) + ")");
    pair = LipPair{static_cast<int32_t>(p[0]), static_cast<int32_t>(p[1])};
    pair_source = "lip_pair";
  } else if (V == 5023) {
    pair = LipPair{metrics::kFlameUpperLipVertex, metrics::kFlameLowerLipVertex};
    pair_source = "FLAME default (3533/3509)";
  }

  std::optional<std::pair<metrics::Landmark, metrics::Landmark>> lip_landmarks;
  nlohmann::json landmark_source;
  if (!a.landmarks.is_none()) {
    if (!default_pair) throw InputError("lip_pair", "give lip_pair or landmarks, not both");
    lip_landmarks = lip_landmarks_from(a, V, landmark_source);
    pair.reset();  // the landmarks replace FLAME's default pair
  } else if (!a.faces.is_none()) {
    throw InputError("faces", "faces are only used with landmarks=");
  }
  const bool has_lip_points = pair.has_value() || lip_landmarks.has_value();

  if (a.metrics.is_none()) {
    // Every metric whose inputs were given (eval's "all" also skips FDD without upper-face regions).
    for (const auto& m : metrics::metric_table()) {
      if (!m.in_all) continue;  // the dialects outside "all" are computed only when named
      const bool ok = m.region == metrics::RegionKind::kLips         ? rs.regions.count(a.lips_region) > 0
                      : m.region == metrics::RegionKind::kUpperFace  ? have_upper && (s->tmpl.has_value() || per_sequence_template)
                      : m.region == metrics::RegionKind::kLipPair    ? has_lip_points
                                                                      : true;
      if (ok) s->names.push_back(m.name);
    }
  } else {
    s->names = metrics::parse_metric_list(comma_list(a.metrics, "metrics"));
  }
  auto needs = [&](metrics::RegionKind k) {
    return std::any_of(s->names.begin(), s->names.end(), [&](const std::string& n) { return metrics::metric_info(n).region == k; });
  };
  if (needs(metrics::RegionKind::kLips)) {
    s->lips = rs.at(a.lips_region);
    s->prov.regions["lips"] = reports::region_json(*s->lips);
  }
  if (a.pred_offsets && !s->tmpl && !per_sequence_template)
    throw InputError("pred_offsets", "offsets need the subject's template (template=)");
  if (needs(metrics::RegionKind::kUpperFace)) {
    s->upper = io::region_union(rs, a.upper_face);
    s->prov.regions["upper_face"] = reports::region_json(*s->upper);
    if (!s->tmpl && !per_sequence_template)
      throw InputError("template", "FDD metrics need the subject's template (template=)");
  }
  if (needs(metrics::RegionKind::kLipPair) && !has_lip_points)
    throw InputError("lip_pair", "the mesh has " + std::to_string(V) + " vertices (not FLAME's 5023); pass lip_pair=(upper, lower)");
  for (const auto& n : s->names) {
    const metrics::RegionKind k = metrics::metric_info(n).region;
    if (k == metrics::RegionKind::kLips || k == metrics::RegionKind::kUpperFace) s->prov.metric_region[n] = metrics::to_string(k);
  }
  s->settings.metrics = s->names;
  if (s->lips) s->settings.lips = &s->lips->indices;
  if (s->upper) s->settings.upper_face = &s->upper->indices;
  if (needs(metrics::RegionKind::kLipPair) && lip_landmarks) {
    s->settings.lip_landmarks = lip_landmarks;
    s->prov.lip_source = landmark_source;
  } else if (needs(metrics::RegionKind::kLipPair)) {
    s->settings.lip_pair = pair;
    s->prov.lip_source = {{"kind", "vertex_pair"}, {"upper", pair->upper}, {"lower", pair->lower}, {"source", pair_source}};
  }
  return s;
}

/// Threads for the frames of one sequence: one per ~50 000 vertex-frames (a few tens of
/// microseconds of work, more than starting a thread costs), at most one per core.
int frame_threads(const VertexArray& gt) {
  static const int cores = [] {  // the CPUs this process may run on (taskset, cgroups' cpusets)
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
    return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  }();
  return static_cast<int>(std::clamp<int64_t>(gt.frames * gt.vertices / 50000, 1, cores));
}

/// Scores one (gt, pred) pair through metrics::score_items, the code path of `lipbench eval`: the
/// sanity checks of pipeline/prediction_checks.hpp, NaN/Inf checks, alignment, the one-pass scorer.
metrics::EvalOutcome score_pair(const ScoreSetup& s, const HeldVertices& gt, const HeldVertices& pred,
                                const std::string& id, const std::string& subject, const Template* tmpl) {
  if (gt.view.vertices != s.vertices)
    throw InputError("gt", "has " + std::to_string(gt.view.vertices) + " vertices; expected " + std::to_string(s.vertices));
  if (pred.view.vertices != gt.view.vertices)
    throw InputError("pred", "has " + std::to_string(pred.view.vertices) + " vertices, gt has " +
                                 std::to_string(gt.view.vertices));
  std::vector<metrics::EvalItem> items(1);
  metrics::EvalItem& it = items[0];
  it.id = id;
  it.subject = subject;
  it.gt = gt.view;
  it.gt_source = "gt";
  it.pred_source = "pred";
  it.template_positions = tmpl ? tmpl->positions_f64.data() : nullptr;
  // converted and checked as eval converts and checks a file (pipeline/prediction_checks.hpp)
  struct HeldPrediction final : metrics::PredictionSource {
    HeldPrediction(const ScoreSetup& setup, const HeldVertices& g, const HeldVertices& p, const Template* t)
        : setup_(setup), gt_(g), pred_(p), tmpl_(t) {}
    metrics::LoadedPrediction load(size_t) override {
      const pipeline::PredictionConventions& c = setup_.conventions;
      if (c.offsets && !tmpl_) throw InputError("pred_offsets", "offsets need the subject's template (template=)");
      VertexArray v = pipeline::converted_to_metres(pred_.view, c, tmpl_);
      if (c.checks) pipeline::check_prediction(v, setup_.pred_fps, gt_.view, setup_.gt_fps, tmpl_, c, "pred");
      return metrics::LoadedPrediction{v, setup_.pred_fps};
    }
    const ScoreSetup& setup_;
    const HeldVertices& gt_;
    const HeldVertices& pred_;
    const Template* tmpl_;
  } source(s, gt, pred, tmpl);
  metrics::EvalOptions eo;
  eo.gt_fps = s.gt_fps;
  eo.pred_fps = s.pred_fps;
  eo.threads = 1;
  eo.frame_threads = frame_threads(gt.view);
  eo.progress = false;
  return metrics::score_items(items, source, s.settings, eo);
}

py::dict values_dict(const metrics::SequenceScore& sc, const std::vector<std::string>& names) {
  py::dict d;
  for (const auto& n : names)
    if (auto it = sc.values.find(n); it != sc.values.end()) d[py::str(n)] = it->second;
  return d;
}

ScoreArgs score_args(py::object templ, py::object regions, py::object metrics, double gt_fps, double pred_fps,
                     py::object lip_pair, bool sanity_checks, py::object landmarks, py::object faces,
                     py::object landmark_ids, std::string pred_units, bool pred_offsets) {
  ScoreArgs a;
  a.pred_units = std::move(pred_units);
  a.pred_offsets = pred_offsets;
  a.landmarks = std::move(landmarks);
  a.faces = std::move(faces);
  a.landmark_ids = std::move(landmark_ids);
  a.templ = std::move(templ);
  a.regions = std::move(regions);
  a.metrics = std::move(metrics);
  a.lip_pair = std::move(lip_pair);
  a.gt_fps = gt_fps;
  a.pred_fps = pred_fps;
  a.sanity_checks = sanity_checks;
  return a;
}

py::dict score(py::object gt, py::object pred, py::object templ, py::object regions, py::object metrics,
               double gt_fps, double pred_fps, py::object lip_pair, bool sanity_checks, py::object landmarks,
               py::object faces, py::object landmark_ids, std::string pred_units, bool pred_offsets) {
  HeldVertices g = held_vertices(gt, "gt");
  HeldVertices p = held_vertices(pred, "pred");
  std::unique_ptr<ScoreSetup> s =
      make_setup(score_args(std::move(templ), std::move(regions), std::move(metrics), gt_fps, pred_fps, std::move(lip_pair),
                            sanity_checks, std::move(landmarks), std::move(faces), std::move(landmark_ids),
                            std::move(pred_units), pred_offsets),
                 g.view.vertices);
  const Template* t = s->tmpl ? &*s->tmpl : nullptr;
  metrics::EvalOutcome out = run_released([&] { return score_pair(*s, g, p, "sequence", "", t); });
  return values_dict(out.sequences.at(0).score, s->names);
}

/// Accumulates sequences; result() is the result JSON of `lipbench eval` over them. Safe to share
/// between threads: add() scores without the GIL and without the lock (calls from several threads
/// overlap), and holds the lock only to set up, reserve the id and append, in the order the calls
/// finish. The lock is never waited for with the GIL held (lock_without_gil), so a thread inside
/// add() that needs the GIL back cannot deadlock with one waiting for the lock.
class Scorer {
 public:
  Scorer(ScoreArgs a) : args_(std::move(a)) {}

  py::dict add(py::object gt, py::object pred, py::object sequence_id, std::string subject, py::object templ) {
    HeldVertices g = held_vertices(gt, "gt");
    HeldVertices p = held_vertices(pred, "pred");
    const ScoreSetup* setup = nullptr;
    std::string id;
    {
      std::unique_lock<std::mutex> lock = lock_without_gil();
      if (!setup_) setup_ = make_setup(args_, g.view.vertices, !templ.is_none());
      setup = setup_.get();  // never replaced once made: read below without the lock
      // ids_ holds the sequences added and those being added (a failed add removes its id)
      id = sequence_id.is_none() ? "sequence_" + std::to_string(ids_.size()) : py::str(sequence_id).cast<std::string>();
      if (!ids_.insert(id).second) throw InputError("sequence_id", "'" + id + "' was already added");
    }
    metrics::EvalOutcome one;
    py::dict values;
    try {
      std::optional<Template> own;
      if (!templ.is_none()) own = template_from(templ, setup->vertices, "template");
      const Template* t = own ? &*own : setup->tmpl ? &*setup->tmpl : nullptr;
      if (setup->upper && !t) throw InputError("template", "FDD metrics need the subject's template (template=)");
      one = run_released([&] { return score_pair(*setup, g, p, id, subject, t); });
      values = values_dict(one.sequences.at(0).score, setup->names);
    } catch (...) {
      std::unique_lock<std::mutex> lock = lock_without_gil();
      ids_.erase(id);
      throw;
    }
    std::unique_lock<std::mutex> lock = lock_without_gil();
    if (outcome_.alignment_policy.empty()) outcome_.alignment_policy = one.alignment_policy;
    outcome_.warnings.insert(outcome_.warnings.end(), one.warnings.begin(), one.warnings.end());
    outcome_.sequences.push_back(std::move(one.sequences.at(0)));
    return values;
  }

  py::object result() {
    nlohmann::json j;
    {
      std::unique_lock<std::mutex> lock = lock_without_gil();
      if (!setup_ || outcome_.sequences.empty()) throw InputError("Scorer", "no sequences were added");
      // The aggregation and the JSON are C++ work on C++ values: without the GIL (the lock is held;
      // a thread waiting for it waits without the GIL, so taking the GIL back cannot deadlock).
      j = run_released([&] {
        metrics::EvalOutcome out = outcome_;
        out.metrics = setup_->names;
        std::vector<metrics::SequenceScore> scores;
        for (const auto& q : out.sequences) scores.push_back(q.score);
        out.summary = metrics::aggregate(scores, out.metrics);
        reports::Provenance prov = setup_->prov;
        prov.command = "lipbench.Scorer";
        prov.data = {{"path", nullptr}, {"layout", "arrays"}, {"fps", setup_->gt_fps}};
        prov.pred = {{"path", nullptr},        {"fps", setup_->pred_fps},          {"condition", nullptr}, {"kind", "arrays"},
                     {"units", setup_->conventions.units}, {"offsets", setup_->conventions.offsets},
                     {"sanity_checks", setup_->conventions.checks}};
        nlohmann::json r = reports::result_json(out, prov);
        r["missing"] = nlohmann::json::array();
        r["unmatched"] = nlohmann::json::array();
        r["coverage"] = {{"split", nullptr}, {"expected", nullptr}, {"scored", out.sequences.size()}, {"missing", 0}, {"unmatched", 0}};
        return r;
      });
    }
    return to_python(j);
  }

  size_t size() {
    std::unique_lock<std::mutex> lock = lock_without_gil();
    return outcome_.sequences.size();
  }

 private:
  /// The lock, waited for with the GIL released (the GIL is held again on return).
  std::unique_lock<std::mutex> lock_without_gil() {
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock()) {
      py::gil_scoped_release nogil;
      lock.lock();
    }
    return lock;
  }

  ScoreArgs args_;
  std::mutex mutex_;
  std::unique_ptr<ScoreSetup> setup_;
  metrics::EvalOutcome outcome_;
  std::set<std::string> ids_;
};

}  // namespace
}  // namespace lipbench::python

PYBIND11_MODULE(_lipbench, m) {
  using namespace lipbench::python;
  namespace py = pybind11;
  m.doc() = "lipbench's C++ core; import the package `lipbench`, not this module (docs/PYTHON.md)";
  m.attr("__version__") = lipbench::kVersion;
  py::register_exception_translator(translate);
  m.def("_set_error_classes", &set_error_classes);
  m.def("_python_message", [](const std::string& call, const std::string& text) {
    return python_message(call_named(call), text);
  });
  m.def("eval", keyworded<Call::kEval>(&eval), py::arg("data"), py::arg("pred"), py::kw_only(), py::arg("split") = py::none(),
        py::arg("regions") = py::none(), py::arg("metrics") = py::none(), py::arg("lip_pair") = py::none(),
        py::arg("pred_fps") = py::none(), py::arg("data_fps") = py::none(), py::arg("condition") = py::none(),
        py::arg("landmarks") = py::none(), py::arg("mesh") = py::none(), py::arg("pred_units") = "m",
        py::arg("pred_offsets") = false, py::arg("sanity_checks") = true, py::arg("require_complete") = false,
        py::arg("threads") = 0, py::arg("subject") = py::none(), py::arg("protocol") = py::none(),
        py::arg("sample") = py::none(), py::arg("sample_metrics") = py::none(), py::arg("sample_naming") = "sample",
        py::arg("pred_resample") = py::none(), py::arg("protocol_force") = false, py::arg("shard") = py::none(),
        py::arg("pred_params") = py::none(), py::arg("flame_model") = py::none(), py::arg("basis") = py::none(),
        py::arg("basis_channels") = py::none());
  m.def(
      "merge", [](py::list results, py::object json) { return in_call(Call::kEval, [&] { return merge_shards(results, json); }); },
      py::arg("results"), py::kw_only(), py::arg("json") = py::none());
  m.def("score", keyworded<Call::kScore>(&score), py::arg("gt"), py::arg("pred"), py::kw_only(),
        py::arg("template") = py::none(), py::arg("regions") = py::none(), py::arg("metrics") = py::none(),
        py::arg("gt_fps") = 30.0, py::arg("pred_fps") = 30.0, py::arg("lip_pair") = py::none(),
        py::arg("sanity_checks") = true, py::arg("landmarks") = py::none(), py::arg("faces") = py::none(),
        py::arg("landmark_ids") = py::none(), py::arg("pred_units") = "m", py::arg("pred_offsets") = false);
  py::class_<Scorer>(m, "Scorer")
      .def(py::init([](py::object templ, py::object regions, py::object metrics, double gt_fps, double pred_fps,
                       py::object lip_pair, bool sanity_checks, py::object landmarks, py::object faces,
                       py::object landmark_ids, std::string pred_units, bool pred_offsets) {
             return in_call(Call::kScore, [&] {
               return std::make_unique<Scorer>(score_args(std::move(templ), std::move(regions), std::move(metrics), gt_fps,
                                                          pred_fps, std::move(lip_pair), sanity_checks, std::move(landmarks),
                                                          std::move(faces), std::move(landmark_ids), std::move(pred_units),
                                                          pred_offsets));
             });
           }),
           py::kw_only(), py::arg("template") = py::none(), py::arg("regions") = py::none(),
           py::arg("metrics") = py::none(), py::arg("gt_fps") = 30.0, py::arg("pred_fps") = 30.0,
           py::arg("lip_pair") = py::none(), py::arg("sanity_checks") = true, py::arg("landmarks") = py::none(),
           py::arg("faces") = py::none(), py::arg("landmark_ids") = py::none(), py::arg("pred_units") = "m",
           py::arg("pred_offsets") = false)
      .def(
          "add",
          [](Scorer& s, py::object gt, py::object pred, py::object sequence_id, std::string subject, py::object templ) {
            return in_call(Call::kScore, [&] {
              return s.add(std::move(gt), std::move(pred), std::move(sequence_id), std::move(subject), std::move(templ));
            });
          },
          py::arg("gt"), py::arg("pred"), py::kw_only(), py::arg("sequence_id") = py::none(), py::arg("subject") = "",
          py::arg("template") = py::none())
      .def("result", [](Scorer& s) { return in_call(Call::kScore, [&] { return s.result(); }); })
      .def("__len__", &Scorer::size);
  bind_imitator(m);
  bind_model(m);
  bind_readers(m);
}
