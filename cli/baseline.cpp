// `lipbench baseline fit|predict`: the non-neural reference methods (docs/BASELINES.md).
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "cli/commands.hpp"
#include "baselines/baselines.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "pipeline/evaluate.hpp"

namespace lipbench::cli {
namespace {

struct FitArgs {
  std::string name, data, split = "train", val_split = "val", out, lambdas;
  uint64_t seed = 1;
  int context = 5, n_mels = 80, max_components = 64;
  double explained = 0.99;
  bool no_cmn = false, quiet = false;
};

struct PredictArgs {
  std::string model, data, split = "test", out;
  bool quiet = false;
};

std::vector<double> parse_lambdas(const std::string& s) {
  std::vector<double> out;
  size_t i = 0;
  while (i <= s.size()) {
    size_t j = s.find(',', i);
    if (j == std::string::npos) j = s.size();
    const std::string t = s.substr(i, j - i);
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (t.empty() || used != t.size()) throw InputError("--lambdas", "expected comma-separated numbers, got '" + s + "'");
    out.push_back(v);
    i = j + 1;
  }
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void run_baseline_fit(const FitArgs& a) {
  if (!baselines::is_baseline_name(a.name))
    throw InputError(a.name, "unknown baseline (valid: static, mean, ridge, retrieval)");
  const auto t0 = std::chrono::steady_clock::now();
  io::LoadOptions lo;
  lo.load_audio = a.name == "ridge" || a.name == "retrieval";
  Dataset d = io::load_dataset(a.data, lo);
  baselines::FitOptions fo;
  fo.name = a.name;
  fo.split = a.split;
  fo.val_split = a.val_split;
  fo.seed = a.seed;
  fo.context = a.context;
  fo.features.n_mels = a.n_mels;
  fo.features.cmn = !a.no_cmn;
  fo.explained = a.explained;
  fo.max_components = a.max_components;
  if (!a.lambdas.empty()) fo.lambdas = parse_lambdas(a.lambdas);
  fo.progress = !a.quiet;
  fo.data_path = a.data;
  baselines::Model m = baselines::fit(d, fo);
  baselines::save_model(a.out, m);
  if (!a.quiet) {
    std::printf("fitted %s on %s split '%s' in %.2f s → %s", a.name.c_str(), a.data.c_str(), a.split.c_str(),
                seconds_since(t0), a.out.c_str());
    if (a.name == "ridge") std::printf(" (K = %s, lambda = %s)", m.metadata["K"].c_str(), m.metadata["lambda"].c_str());
    std::printf("\n");
  }
}

void run_baseline_predict(const PredictArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  baselines::Model m = baselines::load_model(a.model);
  io::LoadOptions lo;
  lo.load_audio = true;  // static/mean use the audio duration for the frame count when present
  Dataset d = io::load_dataset(a.data, lo);
  const std::vector<std::string> ids = pipeline::split_sequence_ids(d, a.split, a.data);
  // The folder is created on the first prediction, after the model/data checks passed.
  bool made = false;
  const int64_t V = m.vertices;
  baselines::PredictOptions po;
  po.progress = !a.quiet;
  baselines::predict(m, d, ids, po, [&](const std::string& id, const std::vector<float>& v, int64_t T) {
    if (!made) {
      std::error_code ec;
      std::filesystem::create_directories(a.out, ec);
      if (ec || !std::filesystem::is_directory(a.out)) throw IOError(a.out, "cannot create the output folder");
      made = true;
    }
    io::write_npy((std::filesystem::path(a.out) / (id + ".npy")).string(), v.data(), {T, V * 3});
  });
  if (!a.quiet)
    std::printf("predicted %zu sequences of split '%s' with %s in %.2f s → %s\n", ids.size(), a.split.c_str(),
                m.name.c_str(), seconds_since(t0), a.out.c_str());
}

}  // namespace

void add_baseline(CLI::App& app) {
  auto* c = app.add_subcommand("baseline", "Fit and run the non-neural baselines: static, mean, ridge, retrieval");
  c->require_subcommand(1);
  auto fa = std::make_shared<FitArgs>();
  auto* f = c->add_subcommand("fit", "Fit a baseline on a dataset split and save it as a model file (safetensors)");
  f->add_option("name", fa->name, "static | mean | ridge | retrieval")->required();
  f->add_option("--data", fa->data, "Dataset (any layout eval reads); ridge/retrieval need its audio")->required();
  f->add_option("--split", fa->split, "Split to fit on")->capture_default_str();
  f->add_option("--out", fa->out, "Model file to write (.safetensors)")->required();
  f->add_option("--seed", fa->seed, "Seed of the randomized PCA (ridge)")->capture_default_str();
  f->add_option("--val-split", fa->val_split, "ridge: split on which lambda is chosen")->capture_default_str();
  f->add_option("--lambdas", fa->lambdas, "ridge: comma-separated lambda grid (default 0.1,1,10,100,1e3,1e4,1e5)");
  f->add_option("--context", fa->context, "ridge: +- frames (30 fps) of log-mel stacked")->capture_default_str();
  f->add_option("--n-mels", fa->n_mels, "ridge/retrieval: mel bands")->capture_default_str();
  f->add_option("--explained", fa->explained, "ridge: PCA explained-variance fraction")->capture_default_str();
  f->add_option("--max-components", fa->max_components, "ridge: upper bound on PCA components")->capture_default_str();
  f->add_flag("--no-cmn", fa->no_cmn, "ridge/retrieval: keep each sequence's mean log-mel (no per-sequence normalisation)");
  f->add_flag("--quiet", fa->quiet, "No progress or summary");
  f->callback([fa] { run_baseline_fit(*fa); });

  auto pa = std::make_shared<PredictArgs>();
  auto* p = c->add_subcommand("predict", "Predict a split with a fitted model: <out>/<id>.npy, (T, V*3) float32, 30 fps");
  p->add_option("model", pa->model, "Model file written by 'baseline fit'")->required();
  p->add_option("--data", pa->data, "Dataset")->required();
  p->add_option("--split", pa->split, "Split to predict")->capture_default_str();
  p->add_option("--out", pa->out, "Output folder")->required();
  p->add_flag("--quiet", pa->quiet, "No progress or summary");
  p->callback([pa] { run_baseline_predict(*pa); });
}

}  // namespace lipbench::cli
