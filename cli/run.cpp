// `lipbench run`: Imitator inference with the in-house runner (docs/RUNNER.md).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <thread>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_hash.hpp"
#include "core/progress.hpp"
#include "core/strings.hpp"
#include "io/audio.hpp"
#include "io/dataset.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/run_inputs.hpp"
#include "pipeline/run_provenance.hpp"
#include "preprocess/output_folder.hpp"
#include "runner/imitator.hpp"

namespace lipbench::cli {
namespace {

namespace fs = std::filesystem;

struct RunArgs {
  std::string model, audio, templ, subject, out, data, split = "test", condition = "2", onehot;
  int threads = 0;
  bool force = false, quiet = false;
};

/// Style weights over the model's identity classes: --subject-onehot w0,w1,... or the one-hot of
/// --condition (an index, or a training subject's name: pipeline/run_inputs.hpp). `condition` is
/// set to {"name", "index", "source"} when a name was given.
std::vector<float> style_weights(const RunArgs& a, const runner::ImitatorConfig& cfg, std::string& label,
                                 nlohmann::json& condition) {
  const int classes = cfg.num_identity_classes;
  std::vector<float> w(static_cast<size_t>(classes), 0.0f);
  if (!a.onehot.empty()) {
    std::vector<std::string> parts = split_commas(a.onehot);
    if (static_cast<int>(parts.size()) != classes)
      throw InputError("--subject-onehot", "expected " + std::to_string(classes) + " comma-separated weights (the model has " +
                                               std::to_string(classes) + " identity classes), got " +
                                               std::to_string(parts.size()));
    for (size_t i = 0; i < parts.size(); ++i) {
      size_t used = 0;
      double v = 0;
      try {
        v = std::stod(parts[i], &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != parts[i].size() || !std::isfinite(v))
        throw InputError("--subject-onehot", "'" + parts[i] + "' is not a number");
      w[i] = static_cast<float>(v);
    }
    label = "onehot:" + a.onehot;
    return w;
  }
  const pipeline::StyleCondition c = pipeline::resolve_condition(a.condition, cfg);
  w[static_cast<size_t>(c.index)] = 1.0f;
  label = std::to_string(c.index);
  if (!c.name.empty()) condition = {{"name", c.name}, {"index", c.index}, {"source", c.source}};
  return w;
}

std::vector<float> audio_16k(const std::vector<float>& samples, int rate, const std::string& source) {
  try {
    return io::resample_samples(samples, rate, 16000);
  } catch (const InputError& e) {
    throw InputError(source, e.what());
  }
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<float> predict_weights(const runner::ImitatorModel& m, const std::vector<float>& audio,
                                   const std::vector<float>& templ, const std::vector<float>& w) {
  const runner::MotionDecoder& md = m.motion();
  std::vector<float> style = md.style_for_weights(w);
  return md.vertices(m.viseme_features(audio.data(), audio.size(), nullptr, style.data()), style.data(), templ.data());
}

void run_single(const RunArgs& a, const runner::ImitatorModel& m, const std::vector<float>& w,
                const std::function<nlohmann::json()>& record) {
  if (a.audio.empty() || a.templ.empty())
    throw InputError("lipbench run", "give --audio A.wav and --template T.npy (or --data D for a whole split)");
  const int vd = m.config().vertice_dim;
  std::vector<float> templ = pipeline::read_run_template(a.templ, a.subject, vd);
  io::Audio au = io::read_audio(a.audio);
  std::vector<float> x = audio_16k(au.samples, au.sample_rate, a.audio);
  if (m.output_frames(x.size()) < 1)
    throw InputError(a.audio, "audio of " + std::to_string(au.duration()) + " s is too short for one output frame");
  std::vector<float> out = predict_weights(m, x, templ, w);
  const int64_t T = static_cast<int64_t>(out.size()) / vd;
  // The prediction and its sidecar P.npy.run.json are committed as a set: an interrupted or failed
  // run leaves neither, and a prediction is never left beside the record of an earlier run. An
  // output that is a stream ("-", a pipe, /dev/stdout) has no place for a sidecar: none is written.
  AtomicFile npy(a.out);
  io::write_npy(npy.temp_path(), out.data(), {T, vd});
  if (npy.streams()) {
    npy.commit();
  } else {
    AtomicFile side(pipeline::run_record_path(a.out, false));
    side.write(record().dump(2) + "\n");
    commit_together({&npy, &side});
  }
  if (!a.quiet)
    std::printf("predicted %lld frames (30 fps) from %.2f s of audio → %s\n", static_cast<long long>(T), au.duration(),
                a.out.c_str());
}

void run_dataset(const RunArgs& a, const runner::ImitatorModel& m, const std::vector<float>& w,
                 const std::function<nlohmann::json()>& record) {
  const auto t0 = std::chrono::steady_clock::now();
  io::LoadOptions lo;
  lo.load_audio = true;
  lo.load_regions = false;
  Dataset d = io::load_dataset(a.data, lo);
  const std::vector<std::string> ids = pipeline::split_sequence_ids(d, a.split, a.data);
  const int vd = m.config().vertice_dim;
  for (const std::string& id : ids) {
    const Sequence& s = d.sequences.at(id);
    if (s.audio.empty()) throw InputError(a.data, "sequence " + id + " has no audio");
    auto t = d.templates.find(s.subject);
    if (t == d.templates.end()) throw InputError(a.data, "no template for subject " + s.subject);
    if (static_cast<int64_t>(t->second.positions.size()) != vd)
      throw InputError(a.data, "subject " + s.subject + " has " + std::to_string(t->second.vertices) +
                                   " vertices but the model predicts " + std::to_string(vd / 3));
  }
  std::error_code ec;
  if (fs::exists(a.out, ec) && !fs::is_empty(a.out, ec) && !a.force)
    throw InputError(a.out, "output folder exists and is not empty (use --force to replace it)");
  preprocess::TempDir tmp{fs::path(a.out + ".tmp-" + std::to_string(getpid()))};
  // std::filesystem throws its own exception type; a read-only or missing parent folder is an
  // IOError naming the output like every other write failure (exit 2, not an internal error).
  if (!fs::create_directories(tmp.path, ec) && ec)
    throw IOError(a.out, "cannot create the output folder: " + ec.message());
  Progress bar("run", static_cast<int64_t>(ids.size()), !a.quiet && Progress::default_enabled());
  int64_t frames = 0;
  for (const std::string& id : ids) {
    check_interrupted();
    const Sequence& s = d.sequences.at(id);
    std::vector<float> x = audio_16k(s.audio, s.sample_rate, s.source);
    if (m.output_frames(x.size()) < 1) throw InputError(s.source, "audio of sequence " + id + " is too short");
    std::vector<float> out = predict_weights(m, x, d.templates.at(s.subject).positions, w);
    const int64_t T = static_cast<int64_t>(out.size()) / vd;
    frames += T;
    try {
      io::write_npy((tmp.path / (id + ".npy")).string(), out.data(), {T, vd});
    } catch (const IOError& e) {
      // Name the file as the user will look for it, not inside the temporary folder.
      throw IOError((fs::path(a.out) / (id + ".npy")).string(), e.reason());
    }
    bar.tick();
  }
  bar.done();
  // DIR/run.json: inside the folder, so that it moves (and is replaced) with the predictions it
  // describes; every reader of prediction folders takes only .npy files and mesh sub-folders.
  nlohmann::json rec = record();
  rec["inputs"]["sequences"] = ids.size();
  try {
    write_file_atomic(pipeline::run_record_path(tmp.path.string(), true), rec.dump(2) + "\n");
  } catch (const IOError& e) {
    throw IOError(pipeline::run_record_path(a.out, true), e.reason());
  }
  check_interrupted();
  preprocess::move_folder_into_place(tmp, a.out, a.force);
  if (!a.quiet)
    std::printf("predicted %zu sequences (%lld frames) of split '%s' in %.2f s → %s\n", ids.size(),
                static_cast<long long>(frames), a.split.c_str(), seconds_since(t0), a.out.c_str());
}

void run_run(const RunArgs& a) {
  int threads = a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  runner::set_runner_threads(threads);
  FileHashTask model_hash(a.model);  // for run.json, hashed (or found in the cache) while the model runs
  runner::ImitatorModel m = runner::ImitatorModel::load(a.model);
  std::string label;
  nlohmann::json condition;
  std::vector<float> w = style_weights(a, m.config(), label, condition);
  if (!a.data.empty() && (!a.audio.empty() || !a.templ.empty() || !a.subject.empty()))
    throw InputError("lipbench run", "--data runs a whole split; do not combine it with --audio/--template/--subject");
  // The provenance record (pipeline/run_provenance.hpp). The hash is of the file opened before
  // the load, not of whatever may replace it while the predictions are computed.
  pipeline::RunRecordRequest q;
  q.model = a.model;
  q.first_token = m.config().first_token;
  q.command_line = g_command_line;
  q.style = label;
  q.model_sha256 = model_hash.result();
  q.inputs = a.data.empty() ? nlohmann::json{{"audio", a.audio}, {"template", a.templ}}
                            : nlohmann::json{{"data", a.data}, {"split", a.split}};
  if (!a.subject.empty()) q.inputs["subject"] = a.subject;
  auto record = [&] {  // when the predictions are written (joins the hash)
    nlohmann::json rec = pipeline::run_record(q);
    if (!condition.is_null()) rec["condition"] = condition;
    return rec;
  };
  if (!a.data.empty()) {
    run_dataset(a, m, w, record);
  } else {
    run_single(a, m, w, record);
  }
}

}  // namespace

void add_run(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  auto* c = app.add_subcommand("run", "Imitator inference with the in-house runner: audio → 30 fps vertices (T, V*3)");
  c->add_option("--model", a->model, "lipbench Imitator model (.safetensors; tools/export_imitator.py converts a checkpoint)")
      ->required();
  c->add_option("--audio", a->audio, "Speech (wav/flac/...; mono-mixed, resampled to 16 kHz)");
  c->add_option("--template", a->templ,
                "Neutral mesh of the target subject: .npy (V,3), a mesh file (.ply/.obj), or templates.pkl with --subject");
  c->add_option("--subject", a->subject, "The subject whose template to take from a templates.pkl --template");
  c->add_option("--data", a->data, "Dataset: predict every sequence of --split (templates and audio from the dataset)");
  c->add_option("--split", a->split, "Split to predict with --data")->capture_default_str();
  c->add_option("--condition", a->condition,
                "Speaking style: index of the training subject (0-based) or a training subject's name (the model "
                "config's train_subjects, else VOCASET's, BIWI's or lipbench synth's training split)")
      ->capture_default_str();
  c->add_option("--subject-onehot", a->onehot,
                "Style weights over the identity classes, comma-separated (e.g. 0,0,0.5,0.5,0,0,0,0); overrides --condition");
  c->add_option("--out", a->out, "Output: P.npy with --audio, a folder of <id>.npy with --data")->required();
  c->add_option("--threads", a->threads, "Threads (default: all cores); results are identical for any count");
  c->add_flag("--force", a->force, "Replace an existing non-empty output folder (--data)");
  c->add_flag("--quiet", a->quiet, "No progress or summary");
  c->callback([a] { run_run(*a); });
}

}  // namespace lipbench::cli
