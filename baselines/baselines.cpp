// fit() and predict() of the four baselines (baselines.hpp).
#include "baselines/baselines.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "baselines/dtw_align.hpp"
#include "baselines/linalg.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/signals.hpp"
#include "core/strings.hpp"
#include "core/atomic_file.hpp"
#include "core/version.hpp"
#include "io/dataset_loader.hpp"
#include "metrics/alignment.hpp"

namespace lipbench::baselines {
namespace {

using nlohmann::json;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

const Template& template_of(const Dataset& d, const Sequence& s) {
  auto it = d.templates.find(s.subject);
  if (it == d.templates.end())
    throw InputError(d.path, "no template for subject '" + s.subject + "' (templates.pkl / template mesh)");
  return it->second;
}

std::vector<std::string> ids_of(const Dataset& d, const std::string& split, const std::string& option) {
  std::vector<std::string> ids;
  try {
    ids = io::split_ids(d, split);
  } catch (const InputError& e) {
    throw OptionError(option, e.what());
  }
  if (ids.empty()) throw OptionError(option, "split '" + split + "' of " + d.path + " has no sequences");
  return ids;
}

/// The baselines' motion rate: 30 fps when the data's rate is a whole multiple of it (VOCASET's
/// 60 fps → G[::2]), else the data's own rate (BIWI's 25 fps: no stride, predictions at 25 fps,
/// which eval reads as BIWI's prediction rate).
double motion_fps(const Dataset& d) {
  if (d.fps > 0 && std::isfinite(d.fps) && metrics::integer_ratio(d.fps / kMotionFps) == 0) return d.fps;
  return kMotionFps;
}

/// G[::k] − template as T×3V doubles at the baselines' motion rate (the training targets): k from
/// the data's frame rate as the evaluation aligns (metrics::ground_truth_stride; 60 fps → G[::2]).
RowMatrixXd motion_offsets(const Dataset& d, const Sequence& s) {
  const Template& t = template_of(d, s);
  int64_t stride = 1;
  try {
    stride = metrics::ground_truth_stride(motion_fps(d), d.fps);
  } catch (const InputError& e) {
    throw InputError(d.path, e.located_reason());
  }
  VertexArray half = s.vertices.every(stride);
  const int64_t V3 = half.vertices * 3;
  if (t.vertices != half.vertices)
    throw InputError(d.path, "template of '" + s.subject + "' has " + std::to_string(t.vertices) +
                                 " vertices but sequence '" + s.id + "' has " + std::to_string(half.vertices));
  RowMatrixXd o(half.frames, V3);
  for (int64_t f = 0; f < half.frames; ++f) {
    const float* p = half.frame(f);
    for (int64_t k = 0; k < V3; ++k) o(f, k) = double(p[k]) - double(t.positions[static_cast<size_t>(k)]);
  }
  return o;
}

int64_t prediction_frames(const Dataset& d, const Sequence& s, bool need_audio) {
  const double fps = motion_fps(d);
  const int64_t n = frames_from_audio(s, fps);
  if (n > 0) return n;
  if (need_audio) throw InputError(s.source, "sequence '" + s.id + "' has no audio (this baseline needs it)");
  return fps == kMotionFps ? (s.vertices.frames + 1) / 2 : s.vertices.frames;  // motion_fps ≠ 30: the data's own rate
}

Tensor tensor_from_matrix(const RowMatrixXd& m) {
  Tensor t;
  t.shape = {m.rows(), m.cols()};
  t.data.resize(static_cast<size_t>(m.size()));
  for (int64_t i = 0; i < m.rows(); ++i)
    for (int64_t j = 0; j < m.cols(); ++j) t.data[static_cast<size_t>(i * m.cols() + j)] = static_cast<float>(m(i, j));
  return t;
}
Tensor tensor_from_vector(const Eigen::VectorXd& v) {
  Tensor t;
  t.shape = {v.size()};
  for (int64_t i = 0; i < v.size(); ++i) t.data.push_back(static_cast<float>(v[i]));
  return t;
}
/// A 2-D tensor as a matrix; a 1-D tensor of n as 1×n.
Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> view(const Tensor& t) {
  if (t.shape.size() == 1) return {t.data.data(), 1, t.shape[0]};
  return {t.data.data(), t.shape.at(0), t.shape.at(1)};
}

json feature_json(const FeatureConfig& c, double fps) {
  return {{"kind", "log_mel"}, {"sample_rate", c.sample_rate}, {"n_fft", c.n_fft}, {"win_length", c.win_length},
          {"hop_length", c.hop_length}, {"n_mels", c.n_mels}, {"fmin", c.fmin}, {"fmax", c.fmax},
          {"log_floor", c.log_floor}, {"cmn", c.cmn}, {"window", "hann_periodic"}, {"mel_scale", "htk"},
          {"fft", "cv::dft"}, {"resampled_to_fps", fps}};
}

void common_metadata(Model& m, const Dataset& d, const FitOptions& opt, const std::vector<std::string>& ids) {
  m.metadata["format"] = "lipbench-baseline";
  m.metadata["format_version"] = "1";
  m.metadata["name"] = m.name;
  m.metadata["vertices"] = std::to_string(m.vertices);
  m.metadata["lipbench_version"] = kVersion;
  m.metadata["data"] = opt.data_path.empty() ? d.path : opt.data_path;
  m.metadata["split"] = opt.split;
  m.metadata["training_ids"] = json(ids).dump();
  const double fps = motion_fps(d);
  m.metadata["fps"] = format_string("%g", fps);
  m.metadata["frames_rule"] =
      fps == kMotionFps ? "round(audio_duration * 30); ceil(T_gt / 2) when a sequence has no audio (static, mean only)"
                        : "round(audio_duration * " + format_string("%g", fps) + "); T_gt when a sequence has no audio (static, mean only)";
}

Model fit_static_mean(const Dataset& d, const FitOptions& opt, const std::vector<std::string>& ids) {
  Model m;
  m.name = opt.name;
  m.vertices = dataset_vertices(d);
  common_metadata(m, d, opt, ids);
  if (opt.name == "mean") {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(m.vertices * 3);
    int64_t frames = 0;
    Progress p("fit mean", static_cast<int64_t>(ids.size()), opt.progress && Progress::default_enabled());
    for (const auto& id : ids) {
      RowMatrixXd o = motion_offsets(d, d.sequences.at(id));
      sum += o.colwise().sum().transpose();
      frames += o.rows();
      p.tick();
    }
    p.done();
    Tensor t = tensor_from_vector(Eigen::VectorXd(sum / double(frames)));
    t.shape = {m.vertices, 3};
    m.tensors["mean_offset"] = std::move(t);
    m.metadata["settings"] = json{{"training_frames", frames}}.dump();
  } else {
    m.metadata["settings"] = json::object().dump();
  }
  return m;
}

double lip_error_mm(const RowMatrixXd& pred_off, const RowMatrixXd& gt_off, const std::vector<int32_t>* lips) {
  const int64_t T = std::min(pred_off.rows(), gt_off.rows());
  double s = 0;
  int64_t n = 0;
  const int64_t V = pred_off.cols() / 3;
  for (int64_t t = 0; t < T; ++t) {
    auto add = [&](int64_t v) {
      const double dx = pred_off(t, 3 * v) - gt_off(t, 3 * v), dy = pred_off(t, 3 * v + 1) - gt_off(t, 3 * v + 1),
                   dz = pred_off(t, 3 * v + 2) - gt_off(t, 3 * v + 2);
      s += std::sqrt(dx * dx + dy * dy + dz * dz);
      ++n;
    };
    if (lips) for (int32_t v : *lips) add(v);
    else for (int64_t v = 0; v < V; ++v) add(v);
  }
  return n ? 1000.0 * s / double(n) : 0.0;
}

void standardiser(const RowMatrixXd& X, Eigen::VectorXd& mu, Eigen::VectorXd& sd) {
  mu = X.colwise().mean().transpose();
  sd.resize(X.cols());
  for (int64_t j = 0; j < X.cols(); ++j) {
    const double v = (X.col(j).array() - mu[j]).square().sum() / double(std::max<int64_t>(X.rows() - 1, 1));
    sd[j] = v > 1e-12 ? std::sqrt(v) : 1.0;
  }
}

RowMatrixXd to_double(const FeatureMatrix& f) { return f.cast<double>(); }

Model fit_ridge(const Dataset& d, const FitOptions& opt, const std::vector<std::string>& ids) {
  if (opt.lambdas.empty()) throw OptionError("lambdas", "the λ grid is empty");
  for (double l : opt.lambdas)
    if (!(l >= 0) || !std::isfinite(l)) throw OptionError("lambdas", "λ must be finite and ≥ 0");
  if (opt.context < 0 || opt.context > 50) throw OptionError("context", "must be in [0, 50]");
  std::vector<std::string> val = ids_of(d, opt.val_split, "val_split");
  Model m;
  m.name = "ridge";
  m.vertices = dataset_vertices(d);
  common_metadata(m, d, opt, ids);
  const int64_t V3 = m.vertices * 3;

  auto build = [&](const std::vector<std::string>& list, const std::string& label, RowMatrixXd& X, RowMatrixXd& Y,
                   std::vector<int64_t>& lengths) {
    std::vector<RowMatrixXd> xs, ys;
    int64_t N = 0;
    Progress p(label, static_cast<int64_t>(list.size()), opt.progress && Progress::default_enabled());
    for (const auto& id : list) {
      const Sequence& s = d.sequences.at(id);
      RowMatrixXd o = motion_offsets(d, s);
      FeatureMatrix f = stack_context(sequence_features(s, opt.features, motion_fps(d), o.rows()), opt.context);
      xs.push_back(to_double(f));
      ys.push_back(std::move(o));
      lengths.push_back(ys.back().rows());
      N += ys.back().rows();
      check_interrupted();
      p.tick();
    }
    p.done();
    X.resize(N, xs.front().cols());
    Y.resize(N, V3);
    int64_t r = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      X.middleRows(r, xs[i].rows()) = xs[i];
      Y.middleRows(r, ys[i].rows()) = ys[i];
      r += xs[i].rows();
    }
  };
  RowMatrixXd X, Y, Xv, Yv;
  std::vector<int64_t> len, len_v;
  build(ids, "ridge features (train)", X, Y, len);
  build(val, "ridge features (val)", Xv, Yv, len_v);

  Eigen::VectorXd mu, sd;
  standardiser(X, mu, sd);
  for (int64_t j = 0; j < X.cols(); ++j) {
    X.col(j) = (X.col(j).array() - mu[j]) / sd[j];
    Xv.col(j) = (Xv.col(j).array() - mu[j]) / sd[j];
  }
  PcaOptions po;
  po.explained = opt.explained;
  po.max_components = opt.max_components;
  po.seed = opt.seed;
  Pca pca = fit_pca(Y, po);
  const int64_t K = pca.components.rows();
  const Eigen::MatrixXd C = (Y.rowwise() - pca.mean.transpose()) * pca.components.transpose();  // N×K
  const Eigen::MatrixXd XtX = X.transpose() * X, XtC = X.transpose() * C;

  const std::vector<int32_t>* lips = nullptr;
  auto lr = d.regions.find("lips");
  if (lr != d.regions.end()) lips = &lr->second.indices;
  json grid = json::array();
  double best = std::numeric_limits<double>::infinity(), best_lambda = opt.lambdas.front();
  Eigen::MatrixXd best_W;
  Progress p("ridge λ grid", static_cast<int64_t>(opt.lambdas.size()), opt.progress && Progress::default_enabled());
  for (double lambda : opt.lambdas) {
    Eigen::MatrixXd W = ridge_solve_gram(XtX, XtC, lambda);
    RowMatrixXd pred = ((Xv * W) * pca.components).rowwise() + pca.mean.transpose();
    const double err = lip_error_mm(pred, Yv, lips);
    grid.push_back({{"lambda", lambda}, {"val_error_mm", err}});
    if (err < best) {  // first minimum on ties: grid order decides
      best = err;
      best_lambda = lambda;
      best_W = W;
    }
    p.tick();
  }
  p.done();

  m.tensors["feature.mean"] = tensor_from_vector(mu);
  m.tensors["feature.std"] = tensor_from_vector(sd);
  m.tensors["pca.mean"] = tensor_from_vector(pca.mean);
  m.tensors["pca.components"] = tensor_from_matrix(RowMatrixXd(pca.components));
  m.tensors["pca.explained_variance"] = tensor_from_vector(pca.explained_variance);
  m.tensors["ridge.weight"] = tensor_from_matrix(RowMatrixXd(best_W));
  m.metadata["feature_config"] = feature_json(opt.features, motion_fps(d)).dump();
  m.metadata["lambda"] = json(best_lambda).dump();
  m.metadata["K"] = std::to_string(K);
  m.metadata["settings"] =
      json{{"context", opt.context},
           {"features", X.cols()},
           {"standardisation", "per dimension, mean and std (ddof 1) of the training frames"},
           {"pca", {{"explained_target", opt.explained}, {"max_components", opt.max_components},
                    {"explained_ratio", pca.explained_ratio.sum()}, {"exact", pca.exact}, {"seed", opt.seed}}},
           {"lambda_grid", grid},
           {"lambda_selection", lips ? "mean lip-vertex L2 error on the val split (mm)" : "mean vertex L2 error on the val split (mm)"},
           {"val_split", opt.val_split},
           {"val_ids", val},
           {"training_frames", X.rows()}}
          .dump();
  return m;
}

Model fit_retrieval(const Dataset& d, const FitOptions& opt, const std::vector<std::string>& ids) {
  Model m;
  m.name = "retrieval";
  m.vertices = dataset_vertices(d);
  common_metadata(m, d, opt, ids);
  std::vector<FeatureMatrix> feats;
  std::vector<RowMatrixXd> offs;
  Progress p("retrieval features", static_cast<int64_t>(ids.size()), opt.progress && Progress::default_enabled());
  int64_t N = 0;
  for (const auto& id : ids) {
    const Sequence& s = d.sequences.at(id);
    offs.push_back(motion_offsets(d, s));
    feats.push_back(sequence_features(s, opt.features, motion_fps(d), offs.back().rows()));
    N += offs.back().rows();
    check_interrupted();
    p.tick();
  }
  p.done();
  RowMatrixXd all(N, opt.features.n_mels);
  int64_t r = 0;
  for (const auto& f : feats) {
    all.middleRows(r, f.rows()) = to_double(f);
    r += f.rows();
  }
  Eigen::VectorXd mu, sd;
  standardiser(all, mu, sd);
  m.tensors["feature.mean"] = tensor_from_vector(mu);
  m.tensors["feature.std"] = tensor_from_vector(sd);
  std::vector<int64_t> frames;
  for (size_t i = 0; i < ids.size(); ++i) {
    RowMatrixXd f = to_double(feats[i]);
    for (int64_t j = 0; j < f.cols(); ++j) f.col(j) = (f.col(j).array() - mu[j]) / sd[j];
    m.tensors["train." + std::to_string(i) + ".features"] = tensor_from_matrix(f);
    m.tensors["train." + std::to_string(i) + ".offsets"] = tensor_from_matrix(offs[i]);
    frames.push_back(offs[i].rows());
  }
  m.metadata["feature_config"] = feature_json(opt.features, motion_fps(d)).dump();
  m.metadata["train_frames"] = json(frames).dump();
  m.metadata["settings"] = json{{"distance", "DTW, Euclidean frame cost on standardised log-mel at 30 fps"},
                                {"selection", "smallest DTW cost / (n + m)"},
                                {"warp", "each test frame takes the mean offset of the training frames the path matches to it"}}
                               .dump();
  return m;
}

FeatureConfig feature_config_from(const Model& m) {
  FeatureConfig c;
  json j = json::parse(m.metadata.at("feature_config"));
  c.sample_rate = j.at("sample_rate").get<int>();
  c.n_fft = j.at("n_fft").get<int>();
  c.win_length = j.at("win_length").get<int>();
  c.hop_length = j.at("hop_length").get<int>();
  c.n_mels = j.at("n_mels").get<int>();
  c.fmin = j.at("fmin").get<double>();
  c.fmax = j.at("fmax").get<double>();
  c.log_floor = j.at("log_floor").get<double>();
  c.cmn = j.at("cmn").get<bool>();
  return c;
}

FeatureMatrix standardise(FeatureMatrix f, const Tensor& mean, const Tensor& sd) {
  for (int64_t j = 0; j < f.cols(); ++j)
    f.col(j) = (f.col(j).array() - mean.data[static_cast<size_t>(j)]) / sd.data[static_cast<size_t>(j)];
  return f;
}

}  // namespace

const std::vector<std::string>& baseline_names() {
  static const std::vector<std::string> n = {"static", "mean", "ridge", "retrieval"};
  return n;
}
bool is_baseline_name(const std::string& name) {
  const auto& n = baseline_names();
  return std::find(n.begin(), n.end(), name) != n.end();
}

int64_t dataset_vertices(const Dataset& d) {
  if (!d.sequences.empty()) return d.sequences.begin()->second.vertices.vertices;
  if (!d.templates.empty()) return d.templates.begin()->second.vertices;
  return 0;
}

Model fit(const Dataset& d, const FitOptions& opt) {
  if (!is_baseline_name(opt.name))
    throw InputError(opt.name, "unknown baseline (valid: static, mean, ridge, retrieval)");
  opt.features.check();
  std::vector<std::string> ids = ids_of(d, opt.split, "split");
  if (opt.name == "static" || opt.name == "mean") return fit_static_mean(d, opt, ids);
  if (opt.name == "ridge") return fit_ridge(d, opt, ids);
  return fit_retrieval(d, opt, ids);
}

void predict(const Model& m, const Dataset& d, const std::vector<std::string>& ids, const PredictOptions& opt,
             const PredictionSink& sink) {
  const int64_t V = dataset_vertices(d);
  const std::string src = m.path.empty() ? "model" : m.path;
  if (V != m.vertices)
    throw InputError(src, "model was fitted on meshes with " + std::to_string(m.vertices) + " vertices but " + d.path +
                              " has " + std::to_string(V));
  const int64_t V3 = V * 3;
  const bool audio = m.name == "ridge" || m.name == "retrieval";
  FeatureConfig fc;
  if (audio) fc = feature_config_from(m);
  Progress p("predict " + m.name, static_cast<int64_t>(ids.size()), opt.progress && Progress::default_enabled());
  for (const auto& id : ids) {
    auto sit = d.sequences.find(id);
    if (sit == d.sequences.end()) throw InputError(d.path, "no sequence '" + id + "'");
    const Sequence& s = sit->second;
    const Template& t = template_of(d, s);
    const int64_t T = prediction_frames(d, s, audio);
    std::vector<float> out(static_cast<size_t>(T * V3));
    // offsets(f, k) in double, added to the template in double, rounded once to float.
    auto emit = [&](const auto& offset_of) {
      for (int64_t f = 0; f < T; ++f)
        for (int64_t k = 0; k < V3; ++k)
          out[static_cast<size_t>(f * V3 + k)] =
              static_cast<float>(double(t.positions[static_cast<size_t>(k)]) + offset_of(f, k));
    };
    if (m.name == "static") {
      emit([](int64_t, int64_t) { return 0.0; });
    } else if (m.name == "mean") {
      const Tensor& mo = m.tensors.at("mean_offset");
      emit([&](int64_t, int64_t k) { return double(mo.data[static_cast<size_t>(k)]); });
    } else if (m.name == "ridge") {
      json settings = json::parse(m.metadata.at("settings"));
      const int ctx = settings.at("context").get<int>();
      FeatureMatrix f = standardise(stack_context(sequence_features(s, fc, motion_fps(d), T), ctx), m.tensors.at("feature.mean"),
                                    m.tensors.at("feature.std"));
      const Eigen::MatrixXd W = view(m.tensors.at("ridge.weight")).cast<double>();
      const Eigen::MatrixXd P = view(m.tensors.at("pca.components")).cast<double>();
      const Eigen::RowVectorXd mu = view(m.tensors.at("pca.mean")).cast<double>();
      const RowMatrixXd off = ((f.cast<double>() * W) * P).rowwise() + mu;
      emit([&](int64_t fr, int64_t k) { return off(fr, k); });
    } else {
      const FeatureMatrix q = standardise(sequence_features(s, fc, motion_fps(d), T), m.tensors.at("feature.mean"),
                                          m.tensors.at("feature.std"));
      const std::vector<int64_t> frames = json::parse(m.metadata.at("train_frames")).get<std::vector<int64_t>>();
      double best = std::numeric_limits<double>::infinity();
      size_t bi = 0;
      for (size_t i = 0; i < frames.size(); ++i) {
        const FeatureMatrix tf = view(m.tensors.at("train." + std::to_string(i) + ".features"));
        const double c = dtw_align_cost(q, tf) / double(q.rows() + tf.rows());
        if (c < best) {
          best = c;
          bi = i;
        }
      }
      const FeatureMatrix tf = view(m.tensors.at("train." + std::to_string(bi) + ".features"));
      const auto to = view(m.tensors.at("train." + std::to_string(bi) + ".offsets"));
      DtwAlignment a = dtw_align(q, tf);
      RowMatrixXd off = RowMatrixXd::Zero(T, V3);
      std::vector<int64_t> count(static_cast<size_t>(T), 0);
      for (auto [i, j] : a.path) {
        off.row(i) += to.row(j).cast<double>();
        ++count[static_cast<size_t>(i)];
      }
      for (int64_t i = 0; i < T; ++i) off.row(i) /= double(count[static_cast<size_t>(i)]);
      emit([&](int64_t fr, int64_t k) { return off(fr, k); });
    }
    sink(id, out, T);
    check_interrupted();
    p.tick();
  }
  p.done();
}

}  // namespace lipbench::baselines
