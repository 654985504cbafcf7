#include "metrics/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <stdexcept>

#include "core/error.hpp"
#include "metrics/fdd.hpp"
#include "metrics/input_checks.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/lve.hpp"
#include "metrics/velocity.hpp"
#include "metrics/vertex_error.hpp"

namespace lipbench::metrics {

namespace {

std::vector<MetricInfo> make_table() {
  const std::string mean = "mean_over_sequences", pooled = "pooled_frames";
  return {
      {"lip_sync", "mm", "imitator", mean, "lip_pair", "lower",
       "DTW_L1(d_G, d_P) / T_G of the lip distance curves d_t = |x_upper - x_lower| * 1000 (3DiFACE/Imitator)"},
      {"lip_max", "mm", "imitator", mean, "lips", "lower",
       "mean over t of max over v in L of |P - G| * 1000 (FaceFormer/Imitator lip vertex error, not squared)"},
      {"l2_lip", "mm", "imitator", mean, "lips", "lower", "mean over t and v in L of |P - G| * 1000"},
      {"l2_lip_imitator", "mm", "imitator", mean, "lips", "lower",
       "sum over t, v in L of |P - G| * 1000 / (T * V), as Imitator's released code (= l2_lip * |L| / V)"},
      {"l2_face", "mm", "imitator", mean, "all_vertices", "lower", "mean over t and all V of |P - G| * 1000"},
      {"lve_codetalker", "m^2", "codetalker", pooled, "lips", "lower",
       "max over v in L of |P - G|^2 per frame (squared, unscaled), mean over all frames of all sequences"},
      {"lve_meshtalk", "m", "meshtalk", mean, "lips", "lower",
       "mean over t of max over v in L of |P - G| after centring each frame's lip vertices on their mean"},
      {"fdd_codetalker", "m^2", "codetalker", mean, "upper_face", "closer_to_zero",
       "mean_v std_t |G - T|^2 - mean_v std_t |P - T|^2 over v in U (template T, ddof 0), signed"},
      {"fdd_abs", "m^2", "facediffuser", mean, "upper_face", "lower", "|fdd_codetalker| per sequence (ABS FDD)"},
      {"mve", "m", "facediffuser", mean, "all_vertices", "lower", "mean over t and all V of |P - G|, meters"},
      {"velocity_error", "mm/frame", "lipbench", mean, "all_vertices", "lower",
       "mean over t >= 1 and all V of |(P_t - P_t-1) - (G_t - G_t-1)| * 1000, per frame at the aligned rate"},
  };
}

std::string valid_names() {
  std::string s;
  for (const MetricInfo& m : metric_table()) s += (s.empty() ? "" : ", ") + m.name;
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

// Distance in mm between the lip points of one frame.
double frame_lip_distance_mm(const float* f, const ScoreSettings& s) {
  std::array<double, 3> u, l;
  if (s.lip_landmarks) {
    u = landmark_position(f, s.lip_landmarks->first);
    l = landmark_position(f, s.lip_landmarks->second);
  } else {
    const float* a = f + 3 * static_cast<int64_t>(s.lip_pair->upper);
    const float* b = f + 3 * static_cast<int64_t>(s.lip_pair->lower);
    u = {a[0], a[1], a[2]};
    l = {b[0], b[1], b[2]};
  }
  const double dx = u[0] - l[0], dy = u[1] - l[1], dz = u[2] - l[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz) * 1000.0;
}

}  // namespace

const std::vector<MetricInfo>& metric_table() {
  static const std::vector<MetricInfo> table = make_table();
  return table;
}

const MetricInfo& metric_info(const std::string& name) {
  for (const MetricInfo& m : metric_table())
    if (m.name == name) return m;
  throw InputError("--metrics", "unknown metric '" + name + "' (valid: " + valid_names() + ")");
}

std::vector<std::string> parse_metric_list(const std::string& spec) {
  const std::string all = trim(spec);
  if (all.empty()) throw InputError("--metrics", "empty metric list (use 'all' or names: " + valid_names() + ")");
  std::vector<std::string> out;
  if (all == "all") {
    for (const MetricInfo& m : metric_table()) out.push_back(m.name);
    return out;
  }
  size_t start = 0;
  while (true) {
    const size_t comma = all.find(',', start);
    const std::string item = trim(all.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (item.empty()) throw InputError("--metrics", "empty name in metric list '" + spec + "'");
    const MetricInfo& m = metric_info(item);
    if (std::find(out.begin(), out.end(), m.name) == out.end()) out.push_back(m.name);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

struct SequenceScorer::State {
  ScoreSettings s;
  int64_t T = 0, V = 0, t = 0;
  std::set<std::string> want;
  bool need_all = false, need_lip_err = false, need_err = false, need_meshtalk = false, need_fdd = false,
       need_vel = false, need_lipdist = false, keep_lip_max = false;
  const int32_t* lips = nullptr;
  size_t n_lips = 0;
  std::vector<double> sq;
  VertexErrorAccumulator err;
  double meshtalk_sum = 0;
  std::optional<FddAccumulator> fdd_acc;
  std::optional<VelocityErrorAccumulator> vel;
  std::vector<double> d_gt, d_pred, lip_max_curve;
};

SequenceScorer::SequenceScorer(int64_t frames, int64_t vertices, const ScoreSettings& s) : st_(std::make_unique<State>()) {
  if (frames <= 0) throw InputError("", "no frames to score (empty sequence after alignment)");
  if (vertices <= 0) throw InputError("", "no vertices to score");
  if (s.metrics.empty()) throw InputError("--metrics", "no metrics requested");
  State& z = *st_;
  z.s = s;
  std::set<std::string>& want = z.want;
  for (const std::string& name : s.metrics) want.insert(metric_info(name).name);
  auto wants = [&](const char* name) { return want.count(name) != 0; };

  const int64_t T = frames, V = vertices;
  z.T = T;
  z.V = V;
  const bool has_lip_points = s.lip_landmarks.has_value() || s.lip_pair.has_value();
  for (const std::string& name : want) {
    const std::string& region = metric_info(name).region;
    if (region == "lips" && s.lips == nullptr)
      throw InputError("", "metric " + name + " needs the lip region");
    if (region == "upper_face" && s.upper_face == nullptr)
      throw InputError("", "metric " + name + " needs the upper-face region");
    if (region == "upper_face" && s.template_positions == nullptr)
      throw InputError("", "metric " + name + " needs the subject's template mesh");
    if (region == "lip_pair" && !has_lip_points)
      throw InputError("", "metric " + name + " needs a lip pair (--lip-pair U,L) or lip landmarks");
  }
  if (wants("velocity_error") && T < 2)
    throw InputError("", "velocity_error needs at least 2 frames, got " + std::to_string(T));
  // Regions are checked when something uses them (a dataset's unused region may not fit).
  bool uses_lips = s.keep_curves, uses_upper = false;
  for (const std::string& name : want) {
    uses_lips = uses_lips || metric_info(name).region == "lips";
    uses_upper = uses_upper || metric_info(name).region == "upper_face";
  }
  if (s.lips && uses_lips) check_region(*s.lips, V, "lip region");
  if (uses_upper) check_region(*s.upper_face, V, "upper-face region");
  const bool has_lips = s.lips != nullptr && uses_lips;
  // What the frame loop has to compute.
  z.need_all = wants("l2_face") || wants("mve");
  z.need_lip_err = has_lips && (wants("lip_max") || wants("l2_lip") || wants("l2_lip_imitator") ||
                                wants("lve_codetalker") || s.keep_curves);
  z.need_err = z.need_all || z.need_lip_err;
  z.need_meshtalk = wants("lve_meshtalk");
  z.need_fdd = wants("fdd_codetalker") || wants("fdd_abs");
  z.need_vel = wants("velocity_error");
  z.need_lipdist = has_lip_points && (wants("lip_sync") || s.keep_curves);
  z.keep_lip_max = s.keep_curves && has_lips;
  if (z.need_lipdist) {
    if (s.lip_landmarks) {
      check_landmark(s.lip_landmarks->first, V, "upper lip landmark");
      check_landmark(s.lip_landmarks->second, V, "lower lip landmark");
    } else if (s.lip_pair) {
      for (int32_t v : {s.lip_pair->upper, s.lip_pair->lower})
        if (v < 0 || v >= V)
          throw InputError("", "lip pair vertex " + std::to_string(v) + " is outside [0, " + std::to_string(V) + ")");
    }
  }

  z.lips = s.lips ? s.lips->data() : nullptr;
  z.n_lips = z.need_lip_err ? s.lips->size() : 0;
  z.sq.resize(z.need_all ? static_cast<size_t>(V) : 0);
  if (z.need_fdd) z.fdd_acc.emplace(s.template_positions, *s.upper_face);
  if (z.need_vel) z.vel.emplace(V);
  if (z.need_lipdist) {
    z.d_gt.resize(static_cast<size_t>(T));
    z.d_pred.resize(static_cast<size_t>(T));
  }
  if (z.keep_lip_max) z.lip_max_curve.resize(static_cast<size_t>(T));
}

SequenceScorer::~SequenceScorer() = default;
SequenceScorer::SequenceScorer(SequenceScorer&&) noexcept = default;
SequenceScorer& SequenceScorer::operator=(SequenceScorer&&) noexcept = default;

int64_t SequenceScorer::frames() const noexcept { return st_->T; }
int64_t SequenceScorer::frames_added() const noexcept { return st_->t; }

void SequenceScorer::add_frame(const float* p, const float* g) {
  State& z = *st_;
  if (z.t >= z.T) throw std::logic_error("SequenceScorer::add_frame: more frames than announced");
  const size_t t = static_cast<size_t>(z.t++);
  if (z.need_err) {
    FrameErrorStats st;
    if (z.need_all && z.need_vel) {  // one pass over the frame for both
      z.vel->add_frame(p, g, z.sq.data());
      st = frame_error_stats_from_squares(z.sq.data(), z.V, z.lips, z.n_lips);
    } else {
      st = frame_error_stats(p, g, z.V, z.lips, z.n_lips, z.need_all, z.sq.data());
    }
    z.err.add(st);
    if (z.keep_lip_max) z.lip_max_curve[t] = std::sqrt(st.lip_max_sq) * 1000.0;
  }
  if (z.need_meshtalk) z.meshtalk_sum += meshtalk_frame_max(p, g, z.lips, z.s.lips->size());
  if (z.need_fdd) z.fdd_acc->add_frame(p, g);
  if (z.need_vel && !z.need_all) z.vel->add_frame(p, g);  // else fused above
  if (z.need_lipdist) {
    z.d_gt[t] = frame_lip_distance_mm(g, z.s);
    z.d_pred[t] = frame_lip_distance_mm(p, z.s);
  }
}

SequenceScore SequenceScorer::finish() {
  State& z = *st_;
  if (z.t != z.T)
    throw std::logic_error("SequenceScorer::finish: " + std::to_string(z.t) + " of " + std::to_string(z.T) + " frames added");
  const int64_t T = z.T;
  SequenceScore out;
  const VertexErrors e = z.err.result(z.V, z.n_lips);
  std::optional<FddResult> f;
  if (z.need_fdd) f = z.fdd_acc->result();
  for (const std::string& name : z.want) {
    double v = 0;
    if (name == "lip_sync") v = lip_sync_mm(z.d_gt, z.d_pred);
    else if (name == "lip_max") v = e.lip_max_mm;
    else if (name == "l2_lip") v = e.l2_lip_mm;
    else if (name == "l2_lip_imitator") v = e.l2_lip_imitator_mm;
    else if (name == "l2_face") v = e.l2_face_mm;
    else if (name == "mve") v = e.mve_m;
    else if (name == "lve_codetalker") {
      out.lve_sum = e.lve_sum_m2;
      out.lve_frames = T;
      v = LveSums{e.lve_sum_m2, T}.mean();
    } else if (name == "lve_meshtalk") v = z.meshtalk_sum / static_cast<double>(T);
    else if (name == "fdd_codetalker") v = f->fdd_codetalker_m2;
    else if (name == "fdd_abs") v = f->fdd_abs_m2;
    else if (name == "velocity_error") v = z.vel->result_mm();
    out.values[name] = v;
  }
  if (z.s.keep_curves) {
    out.lip_distance_gt = std::move(z.d_gt);
    out.lip_distance_pred = std::move(z.d_pred);
    out.lip_max_per_frame = std::move(z.lip_max_curve);
  }
  return out;
}

SequenceScore score_sequence(const VertexArray& pred, const VertexArray& gt, const ScoreSettings& s) {
  check_same_shape(pred, gt);
  SequenceScorer scorer(pred.frames, pred.vertices, s);
  for (int64_t t = 0; t < pred.frames; ++t) scorer.add_frame(pred.frame(t), gt.frame(t));
  return scorer.finish();
}

std::map<std::string, double> aggregate(const std::vector<SequenceScore>& seqs, const std::vector<std::string>& metrics) {
  if (seqs.empty()) throw InputError("", "no sequences to aggregate");
  std::map<std::string, double> out;
  for (const std::string& name : metrics) {
    const MetricInfo& info = metric_info(name);
    for (size_t i = 0; i < seqs.size(); ++i)
      if (seqs[i].values.count(name) == 0)
        throw InputError("", "sequence " + std::to_string(i) + " has no value for metric " + name);
    if (info.aggregation == "pooled_frames") {
      std::vector<LveSums> sums;
      sums.reserve(seqs.size());
      for (const SequenceScore& q : seqs) sums.push_back({q.lve_sum, q.lve_frames});
      out[name] = lve_codetalker_pooled(sums);
    } else {
      double sum = 0;
      for (const SequenceScore& q : seqs) sum += q.values.at(name);
      out[name] = sum / static_cast<double>(seqs.size());
    }
  }
  return out;
}

}  // namespace lipbench::metrics
