// Baselines: features, PCA, ridge, DTW against independent references (hand formulas, numpy,
// brute force), the model file, and the end-to-end claim on the synthetic mini set.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "baselines/baselines.hpp"
#include "baselines/dtw_align.hpp"
#include "baselines/features.hpp"
#include "baselines/linalg.hpp"
#include "core/error.hpp"
#include "io/npy.hpp"
#include "io/safetensors.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::baselines;
using nlohmann::json;

namespace {

const std::string kRef = std::string(LIPBENCH_SOURCE_DIR) + "/tests/baselines/reference.py";

void python(const std::string& args) {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + kRef + " " + args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
}

Eigen::MatrixXd read_matrix(const std::string& path) {
  io::NdArray a = io::read_npy(path);
  REQUIRE(a.shape.size() <= 2);
  const int64_t r = a.shape.empty() ? 1 : a.shape[0], c = a.shape.size() == 2 ? a.shape[1] : 1;
  std::vector<double> v = a.to_double();
  Eigen::MatrixXd m(r, c);
  for (int64_t i = 0; i < r; ++i)
    for (int64_t j = 0; j < c; ++j) m(i, j) = v[static_cast<size_t>(i * c + j)];
  return m;
}

json read_json(const std::string& path) {
  std::ifstream f(path);
  REQUIRE(f.good());
  return json::parse(f);
}

// Hand-computed HTK mel (independent of baselines::hz_to_mel).
double mel(double hz) { return 2595.0 * std::log10(1.0 + hz / 700.0); }
double hz(double m) { return 700.0 * (std::pow(10.0, m / 2595.0) - 1.0); }

}  // namespace

TEST_CASE("log-mel of a pure tone peaks in the band whose centre is nearest", "[baselines][features]") {
  FeatureConfig c;  // 80 bands from 0 to 8000 Hz at 16 kHz
  c.cmn = false;
  for (int band : {10, 30, 55}) {
    // Centre of band m: point m+1 of the n_mels+2 equally spaced mel points.
    const double centre = hz(mel(0) + (mel(8000) - mel(0)) * (band + 1) / 81.0);
    std::vector<float> x(16000);
    for (size_t i = 0; i < x.size(); ++i)
      x[i] = static_cast<float>(0.5 * std::sin(2 * 3.14159265358979323846 * centre * double(i) / 16000.0));
    FeatureMatrix m = log_mel(x.data(), x.size(), c);
    REQUIRE(m.rows() == 1 + 16000 / 160);
    REQUIRE(m.cols() == 80);
    Eigen::Index arg = 0;
    m.row(50).maxCoeff(&arg);
    CHECK(arg == band);
  }
}

TEST_CASE("log-mel of silence is log(floor), frames are centred on i·hop", "[baselines][features]") {
  FeatureConfig c;
  std::vector<float> x(1600, 0.0f);
  FeatureMatrix m = log_mel(x.data(), x.size(), c);
  CHECK(m.rows() == 11);
  CHECK(m(3, 7) == Approx(std::log(1e-6)));
  c.win_length = 1024;
  CHECK_THROWS_AS(c.check(), InputError);
}

TEST_CASE("resample_frames interpolates linearly, stack_context clamps at the edges", "[baselines][features]") {
  FeatureMatrix f(4, 1);
  f << 0, 10, 20, 30;  // 100 Hz
  FeatureMatrix r = resample_frames(f, 100, 30, 3);  // t = 0, 1/30, 2/30 s → positions 0, 3.33, 6.67
  CHECK(r(0, 0) == Approx(0));
  CHECK(r(1, 0) == Approx(30));  // past the end: last frame
  FeatureMatrix g(3, 1);
  g << 1, 2, 3;
  FeatureMatrix h = resample_frames(g, 30, 100, 4);  // positions 0, 0.3, 0.6, 0.9
  CHECK(h(1, 0) == Approx(1.3));
  CHECK(h(3, 0) == Approx(1.9));
  FeatureMatrix s = stack_context(g, 1);
  REQUIRE(s.cols() == 3);
  CHECK(s.row(0) == (Eigen::RowVector3f() << 1, 1, 2).finished());
  CHECK(s.row(2) == (Eigen::RowVector3f() << 2, 3, 3).finished());
}

TEST_CASE("ridge closed form equals numpy's np.linalg.solve", "[baselines][ridge]") {
  test::ScratchDir dir("ridge");
  python("ridge " + dir.path.string());
  Eigen::MatrixXd X = read_matrix(dir / "X.npy"), Y = read_matrix(dir / "Y.npy"), W = read_matrix(dir / "W.npy");
  Eigen::MatrixXd got = ridge_solve(X, Y, 0.7);
  REQUIRE(got.rows() == 8);
  REQUIRE(got.cols() == 3);
  CHECK((got - W).cwiseAbs().maxCoeff() < 1e-10);
  CHECK_THROWS_AS(ridge_solve(X, Y, -1.0), InputError);
  CHECK_THROWS_AS(ridge_solve(X, Y.topRows(3), 1.0), InputError);
}

TEST_CASE("PCA explained variance and components equal numpy's SVD", "[baselines][pca]") {
  test::ScratchDir dir("pca");
  python("pca " + dir.path.string());
  Eigen::MatrixXd X = read_matrix(dir / "X.npy"), ratio = read_matrix(dir / "ratio.npy"), vt = read_matrix(dir / "vt.npy");
  SECTION("exact path, all components") {
    PcaOptions o;
    o.explained = 1.0;
    o.max_components = 40;
    Pca p = fit_pca(X, o);
    CHECK(p.exact);
    REQUIRE(p.components.rows() >= 6);
    for (int k = 0; k < 6; ++k) {
      CHECK(p.explained_ratio[k] == Approx(ratio(k, 0)).epsilon(1e-9));
      // Same direction up to sign.
      CHECK(std::abs(p.components.row(k).dot(vt.row(k))) == Approx(1.0).epsilon(1e-8));
    }
    CHECK((p.components * p.components.transpose() - Eigen::MatrixXd::Identity(p.components.rows(), p.components.rows()))
              .cwiseAbs()
              .maxCoeff() < 1e-8);
  }
  SECTION("K chosen by explained variance") {
    PcaOptions o;
    o.explained = 0.99;
    Pca p = fit_pca(X, o);
    double cum = 0;
    int64_t k_ref = 0;
    while (cum < 0.99) cum += ratio(k_ref++, 0);
    CHECK(p.components.rows() == k_ref);
  }
  SECTION("randomized path") {
    PcaOptions o;
    o.explained = 1.0;
    o.max_components = 5;
    o.exact_limit = 0;
    Pca p = fit_pca(X, o);
    CHECK_FALSE(p.exact);
    REQUIRE(p.components.rows() == 5);
    for (int k = 0; k < 5; ++k) {
      CHECK(p.explained_ratio[k] == Approx(ratio(k, 0)).epsilon(1e-7));
      CHECK(std::abs(p.components.row(k).dot(vt.row(k))) == Approx(1.0).epsilon(1e-6));
    }
  }
}

TEST_CASE("multi-dimensional DTW equals a brute-force search over all paths", "[baselines][dtw]") {
  std::mt19937 g(3);
  std::normal_distribution<float> nd;
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 1 + trial % 5, m = 1 + (trial / 5) % 5;
    FeatureMatrix a(n, 3), b(m, 3);
    for (int i = 0; i < a.size(); ++i) a.data()[i] = nd(g);
    for (int i = 0; i < b.size(); ++i) b.data()[i] = nd(g);
    auto c = [&](int i, int j) { return (a.row(i).cast<double>() - b.row(j).cast<double>()).norm(); };
    // Every monotone path from (0,0) to (n−1,m−1) with steps (1,1), (1,0), (0,1).
    std::function<double(int, int)> best = [&](int i, int j) -> double {
      if (i == n - 1 && j == m - 1) return c(i, j);
      double r = std::numeric_limits<double>::infinity();
      if (i + 1 < n && j + 1 < m) r = std::min(r, best(i + 1, j + 1));
      if (i + 1 < n) r = std::min(r, best(i + 1, j));
      if (j + 1 < m) r = std::min(r, best(i, j + 1));
      return c(i, j) + r;
    };
    const double ref = best(0, 0);
    DtwAlignment al = dtw_align(a, b);
    CHECK(al.cost == Approx(ref).epsilon(1e-12));
    CHECK(dtw_align_cost(a, b) == Approx(ref).epsilon(1e-12));
    REQUIRE(al.path.front() == std::make_pair<int64_t, int64_t>(0, 0));
    REQUIRE(al.path.back() == std::make_pair<int64_t, int64_t>(n - 1, m - 1));
    double along = 0;
    for (size_t k = 0; k < al.path.size(); ++k) {
      along += c(static_cast<int>(al.path[k].first), static_cast<int>(al.path[k].second));
      if (k) {
        const int64_t di = al.path[k].first - al.path[k - 1].first, dj = al.path[k].second - al.path[k - 1].second;
        CHECK(((di == 1 || di == 0) && (dj == 1 || dj == 0) && di + dj >= 1));
      }
    }
    CHECK(along == Approx(ref).epsilon(1e-12));
  }
  FeatureMatrix a(2, 3), b(2, 2);
  a.setZero();
  b.setZero();
  CHECK_THROWS_AS(dtw_align(a, b), InputError);
}

TEST_CASE("model files: round trip and refusal of foreign or inconsistent files", "[baselines][model]") {
  test::ScratchDir dir("model");
  Model m;
  m.name = "mean";
  m.vertices = 2;
  m.metadata = {{"format", "lipbench-baseline"}, {"format_version", "1"}, {"name", "mean"}, {"vertices", "2"}};
  m.tensors["mean_offset"] = {{2, 3}, {1, 2, 3, 4, 5, 6}};
  save_model(dir / "m.safetensors", m);
  Model back = load_model(dir / "m.safetensors");
  CHECK(back.name == "mean");
  CHECK(back.tensors.at("mean_offset").data == m.tensors.at("mean_offset").data);

  m.metadata["vertices"] = "3";  // table now expects [3, 3]
  save_model(dir / "bad.safetensors", m);
  try {
    load_model(dir / "bad.safetensors");
    FAIL("accepted a mis-shaped tensor");
  } catch (const FormatError& e) {
    CHECK(std::string(e.what()).find("bad.safetensors") != std::string::npos);
    CHECK(std::string(e.what()).find("tensor 'mean_offset' has wrong shape") != std::string::npos);
  }
  python("safetensors " + (dir / "foreign.safetensors"));
  try {
    load_model(dir / "foreign.safetensors");
    FAIL("accepted a foreign safetensors file");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("foreign.safetensors: not a lipbench baseline model") != std::string::npos);
  }
}

// ---- end to end on the synthetic mini set ----

namespace {

struct MiniRun {
  test::ScratchDir dir{"baselines-mini"};
  std::string data, ref;
  std::map<std::string, json> results;
  std::map<std::string, double> fit_seconds;
  MiniRun() {
    data = dir / "mini";
    ref = dir / "ref";
    std::filesystem::create_directories(ref);
    auto r = test::lipbench("synth --preset mini --out " + data + " -q");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    python("synth " + data + " " + ref);
    for (const std::string name : {"static", "mean", "ridge", "retrieval"}) {
      const std::string model = dir / (name + ".safetensors"), pred = dir / ("pred_" + name);
      auto f = test::lipbench("baseline fit " + name + " --data " + data + " --split train --out " + model + " --quiet");
      INFO(f.err);
      REQUIRE(f.exit_code == 0);
      auto p = test::lipbench("baseline predict " + model + " --data " + data + " --split test --out " + pred + " --quiet");
      INFO(p.err);
      REQUIRE(p.exit_code == 0);
      const std::string js = dir / (name + ".json");
      auto e = test::lipbench("eval --data " + data + " --pred " + pred + " --split test --quiet --json " + js);
      INFO(e.err);
      REQUIRE(e.exit_code == 0);
      results[name] = read_json(js);
    }
  }
  double metric(const std::string& method, const std::string& m) {
    return results.at(method).at("metrics").at(m).at("value").get<double>();
  }
};

MiniRun& mini() {
  static MiniRun run;
  return run;
}

std::vector<float> read_pred(const std::string& path) { return io::read_npy(path).to_float(); }

void e2e_1() {
  MiniRun& r = mini();
  json frames = read_json(r.ref + "/frames.json");
  REQUIRE(frames.size() == 6);
  std::vector<float> tmpl = read_pred(r.ref + "/template_SynthTalk_000006_TA.npy");
  for (auto& [id, n] : frames.items()) {
    io::NdArray a = io::read_npy(r.dir / ("pred_static/" + id + ".npy"));
    REQUIRE(a.shape == std::vector<int64_t>{n.get<int64_t>(), 3000});
    std::vector<float> v = a.to_float();
    for (int64_t t = 0; t < n.get<int64_t>(); ++t)
      for (size_t k = 0; k < 3000; ++k) REQUIRE(v[static_cast<size_t>(t) * 3000 + k] == tmpl[k]);
  }
}

void e2e_2() {
  MiniRun& r = mini();
  std::vector<float> tmpl = read_pred(r.ref + "/template_SynthTalk_000006_TA.npy");
  std::vector<double> mo = io::read_npy(r.ref + "/mean_offset.npy").to_double();
  REQUIRE(mo.size() == 3000);
  double motion = 0;
  for (double x : mo) motion = std::max(motion, std::abs(x));
  REQUIRE(motion > 1e-4);  // the check below is not vacuous
  std::vector<float> v = read_pred(r.dir / "pred_mean/SynthTalk_000006_TA_sentence23.npy");
  for (size_t t = 0; t < v.size() / 3000; ++t)
    for (size_t k = 0; k < 3000; ++k) REQUIRE(std::abs(double(v[t * 3000 + k]) - (double(tmpl[k]) + mo[k])) < 1e-7);
}

void e2e_3() {
  MiniRun& r = mini();
  for (const std::string m : {"lip_sync", "lip_max", "l2_lip", "l2_face"})
    WARN(m << ": static " << r.metric("static", m) << ", mean " << r.metric("mean", m) << ", ridge "
           << r.metric("ridge", m) << ", retrieval " << r.metric("retrieval", m));
  CHECK(r.metric("ridge", "lip_max") < r.metric("static", "lip_max"));
  CHECK(r.metric("ridge", "lip_sync") < r.metric("static", "lip_sync"));
  CHECK(r.metric("ridge", "l2_lip") < r.metric("static", "l2_lip"));
  CHECK(r.metric("retrieval", "lip_sync") < r.metric("static", "lip_sync"));
  for (const std::string name : {"static", "mean", "ridge", "retrieval"})
    CHECK(r.results.at(name).at("sequences").size() == 6);
}

void e2e_4() {
  MiniRun& r = mini();
  for (const std::string name : {"ridge", "retrieval"}) {
    const std::string model2 = r.dir / (name + "2.safetensors"), pred2 = r.dir / ("pred2_" + name);
    REQUIRE(test::lipbench("baseline fit " + name + " --data " + r.data + " --out " + model2 + " --quiet").exit_code == 0);
    REQUIRE(test::lipbench("baseline predict " + model2 + " --data " + r.data + " --out " + pred2 + " --quiet").exit_code == 0);
    auto slurp = [](const std::string& p) {
      std::ifstream f(p, std::ios::binary);
      return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    };
    CHECK(slurp(model2) == slurp(r.dir / (name + ".safetensors")));
    size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(pred2)) {
      CHECK(slurp(e.path().string()) == slurp(r.dir / ("pred_" + name + "/" + e.path().filename().string())));
      ++files;
    }
    CHECK(files == 6);  // the 6 test sentences of frames.json: an empty folder compares nothing
  }
}

void e2e_5() {
  MiniRun& r = mini();
  auto bad = test::lipbench("baseline fit lstm --data " + r.data + " --out " + (r.dir / "x.safetensors"));
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("lstm: unknown baseline") != std::string::npos);
  auto split = test::lipbench("baseline fit mean --data " + r.data + " --split nosuch --out " + (r.dir / "x.safetensors"));
  CHECK(split.exit_code == 2);
  CHECK(split.err.find("--split") != std::string::npos);
  CHECK(split.err.find("nosuch") != std::string::npos);
  auto psplit = test::lipbench("baseline predict " + (r.dir / "mean.safetensors") + " --data " + r.data +
                               " --split nosuch --out " + (r.dir / "px"));
  CHECK(psplit.exit_code == 2);
  CHECK(psplit.err.find("--split") != std::string::npos);
  // A model file of the wrong kind.
  python("safetensors " + (r.dir / "foreign.safetensors"));
  auto kind = test::lipbench("baseline predict " + (r.dir / "foreign.safetensors") + " --data " + r.data + " --out " +
                             (r.dir / "py"));
  CHECK(kind.exit_code == 2);
  CHECK(kind.err.find("foreign.safetensors: not a lipbench baseline model") != std::string::npos);
  auto text = test::lipbench("baseline predict " + (r.data + "/splits.json") + " --data " + r.data +
                             " --out " + (r.dir / "pz"));
  CHECK(text.exit_code == 2);
  CHECK(text.err.find("splits.json") != std::string::npos);
  // V mismatch: a model fitted on tiny (V = 400) against mini (V = 1000).
  const std::string tiny = r.dir / "tiny";
  REQUIRE(test::lipbench("synth --preset tiny --out " + tiny + " -q").exit_code == 0);
  REQUIRE(test::lipbench("baseline fit mean --data " + tiny + " --out " + (r.dir / "tiny_mean.safetensors") + " --quiet")
              .exit_code == 0);
  auto vm = test::lipbench("baseline predict " + (r.dir / "tiny_mean.safetensors") + " --data " + r.data + " --out " +
                           (r.dir / "pv"));
  CHECK(vm.exit_code == 2);
  CHECK(vm.err.find("tiny_mean.safetensors: model was fitted on meshes with 400 vertices") != std::string::npos);
  CHECK(std::count(vm.err.begin(), vm.err.end(), '\n') == 1);
  CHECK_FALSE(std::filesystem::exists(r.dir / "pv"));
}

void e2e_6() {
  MiniRun& r = mini();
  const std::string out = r.dir / "lb";
  auto lb = test::lipbench("leaderboard --data " + r.data + " --split test --methods static,ridge," +
                           (r.dir / "pred_retrieval") + " --out " + out + " --quiet");
  INFO(lb.err);
  REQUIRE(lb.exit_code == 0);
  CHECK(lb.out.empty());  // --quiet: the table is in leaderboard.md, not on stdout
  std::ifstream md(out + "/leaderboard.md");
  CHECK(std::string(std::istreambuf_iterator<char>(md), {}).find("lip_max (mm)") != std::string::npos);
  json j = read_json(out + "/leaderboard.json");
  REQUIRE(j.at("methods").size() == 3);
  CHECK(j.at("methods")[0].at("name") == "static");
  CHECK(j.at("methods")[2].at("name") == "pred_retrieval");
  // Same numbers as eval run by hand on the same predictions.
  CHECK(j.at("methods")[2].at("summary").at("lip_sync").get<double>() == r.metric("retrieval", "lip_sync"));
  CHECK(j.at("methods")[1].at("summary").at("lip_max").get<double>() == Approx(r.metric("ridge", "lip_max")).epsilon(1e-12));
  CHECK(j.at("best").at("lip_max") == "ridge");
  CHECK(std::filesystem::exists(out + "/leaderboard.md"));
  CHECK(std::filesystem::exists(out + "/leaderboard.csv"));
  CHECK(std::filesystem::exists(out + "/ridge.json"));
  CHECK(std::filesystem::exists(out + "/work/ridge.safetensors"));
  std::ifstream csv(out + "/leaderboard.csv");
  std::string header;
  std::getline(csv, header);
  CHECK(header.rfind("method,", 0) == 0);
  auto unknown = test::lipbench("leaderboard --data " + r.data + " --methods static,nonexistent_dir --out " + out);
  CHECK(unknown.exit_code == 2);
  CHECK(unknown.err.find("nonexistent_dir: neither a baseline") != std::string::npos);
}

}  // namespace

// One test case (one process under ctest) so the mini set is generated and fitted once.
TEST_CASE("baselines end to end on the synthetic mini set", "[baselines][e2e][slow]") {
  SECTION("static predicts the template exactly, with round(duration·30) frames") { e2e_1(); }
  SECTION("mean predicts template + numpy's mean training offset") { e2e_2(); }
  SECTION("on mini, ridge beats static on lip_max, lip_sync, l2_lip; retrieval beats it on lip_sync") { e2e_3(); }
  SECTION("fits and predictions are bit-identical on a rerun") { e2e_4(); }
  SECTION("baseline errors exit 2 with one line naming the argument or file") { e2e_5(); }
  SECTION("leaderboard: one table over baselines and a prediction folder") { e2e_6(); }
}

}  // namespace LIPBENCH_UNITY_ID
