#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "io/h5store.hpp"
#include "io/predictions.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {
nlohmann::json expected() {
  std::ifstream in(test::fixture("dataset/expected.json"));
  return nlohmann::json::parse(in);
}

// The first 6 and last 6 floats of a sequence against numpy's values.
void check_sequence(const Sequence& s, const nlohmann::json& e) {
  REQUIRE(s.vertices.frames == e["T"].get<int64_t>());
  std::vector<float> first(s.vertices.frame(0), s.vertices.frame(0) + 6);
  const float* last = s.vertices.frame(s.vertices.frames - 1) + s.vertices.vertices * 3 - 6;
  for (int i = 0; i < 6; ++i) {
    CHECK(first[i] == Approx(e["first"][i].get<double>()).epsilon(1e-7));
    CHECK(last[i] == Approx(e["last"][i].get<double>()).epsilon(1e-7));
  }
}
}  // namespace

TEST_CASE("raw VOCASET layout: memory-mapped rows, out-of-order rows gathered", "[io][dataset]") {
  auto exp = expected();
  std::string root = test::fixture("dataset/raw");
  CHECK(io::detect_layout(root) == "vocaset_raw");
  io::LoadOptions opt;
  opt.load_audio = true;
  Dataset d = io::load_dataset(root, opt);
  CHECK(d.layout == "vocaset_raw");
  CHECK(d.fps == 60);
  REQUIRE(d.sequences.size() == 4);
  REQUIRE(exp["sequences"].size() == 4);  // the loop checks what the expected file lists
  for (auto& [id, e] : exp["sequences"].items()) check_sequence(d.sequences.at(id), e);
  const Sequence& s = d.sequences.at("FaceTalk_170728_03272_TA_sentence22");
  CHECK(s.subject == "FaceTalk_170728_03272_TA");
  CHECK(s.sentence == "sentence22");
  CHECK(s.vertices.pages != nullptr);  // a view into the map, not a copy
  CHECK(s.sample_rate == 22000);
  CHECK(s.audio.size() == static_cast<size_t>(31 * 22000 / 60));
  CHECK(s.audio[1] == Approx((1 % 200 - 100) / 32768.0));
  CHECK(d.templates.at("FaceTalk_170809_00138_TA").positions[0] ==
        Approx(exp["templates"]["FaceTalk_170809_00138_TA"][0].get<double>()));
  // regions.json beside the data and VOCASET's standard split
  CHECK(d.lip_pair->upper == 4);
  CHECK(d.regions.at("lips").indices == std::vector<int32_t>{3, 4, 5, 6});
  CHECK(io::split_ids(d, "train") ==
        std::vector<std::string>{"FaceTalk_170728_03272_TA_sentence22", "FaceTalk_170728_03272_TA_sentence23"});
  CHECK(io::split_ids(d, "test").size() == 2);
  CHECK_THROWS_WITH(io::split_ids(d, "dev"), Contains("no split 'dev'"));
}

TEST_CASE("FaceFormer layout with wav and templates", "[io][dataset]") {
  auto exp = expected();
  std::string root = test::fixture("dataset/faceformer");
  CHECK(io::detect_layout(root) == "faceformer");
  io::LoadOptions opt;
  opt.load_audio = true;
  Dataset d = io::load_dataset(root, opt);
  REQUIRE(d.sequences.size() == 4);
  REQUIRE(exp["sequences"].size() == 4);  // the loop checks what the expected file lists
  for (auto& [id, e] : exp["sequences"].items()) check_sequence(d.sequences.at(id), e);
  CHECK(d.sequences.begin()->second.sample_rate == 22000);
  CHECK_FALSE(d.sequences.begin()->second.audio.empty());
}

TEST_CASE("external sequences: per-frame meshes sorted numerically, npy, fps required", "[io][dataset]") {
  auto exp = expected();
  std::string root = test::fixture("dataset/external/actor_a");
  CHECK(io::detect_layout(root) == "external");
  CHECK_THROWS_WITH(io::load_dataset(root), Contains("data_fps"));
  io::LoadOptions opt;
  opt.data_fps = 25;
  Dataset d = io::load_dataset(root, opt);
  REQUIRE(d.sequences.size() == 2);
  const Sequence& t1 = d.sequences.at("take1");
  CHECK(t1.subject == "actor_a");
  CHECK(t1.fps == 25);
  REQUIRE(t1.vertices.frames == 12);
  // frame_1..frame_12 in numeric order: the last frame is frame_12's
  const float* last = t1.vertices.frame(11) + t1.vertices.vertices * 3 - 6;
  for (int i = 0; i < 6; ++i) CHECK(last[i] == Approx(exp["external"]["take1_last"][i].get<double>()).epsilon(1e-6));
  CHECK(d.sequences.at("take2").vertices.frames == 9);
  CHECK(d.faces.size() == 18);
}

TEST_CASE("bad datasets are errors naming the file", "[io][dataset]") {
  CHECK_THROWS_WITH(io::load_dataset(test::fixture("dataset/bad_vcount")),
                    Contains("FaceTalk_170728_03272_TA_sentence01.npy") && Contains("21"));
  CHECK_THROWS_WITH(io::load_dataset(test::fixture("dataset/bad_index")),
                    Contains("subj_seq_to_idx.pkl") && Contains("row 99"));
  CHECK_THROWS_WITH(io::load_dataset(test::fixture("dataset/not_a_dataset")),
                    Contains("not a dataset folder") && Contains("notes.txt"));
  CHECK_THROWS_WITH(io::load_dataset(test::fixture("dataset/nowhere")), Contains("no such file or folder"));
}

TEST_CASE("sequence ids split at the last underscore", "[io][dataset]") {
  auto [s, q] = io::split_sequence_id("FaceTalk_170731_00024_TA_sentence21");
  CHECK(s == "FaceTalk_170731_00024_TA");
  CHECK(q == "sentence21");
}

TEST_CASE("prediction folders: conditions and their selection", "[io][predictions]") {
  test::ScratchDir dir("pred");
  auto touch = [&](const std::string& n) { std::ofstream(dir / n) << "x"; };
  touch("A_sentence01_condition_X.npy");
  touch("A_sentence01_condition_Y.npy");
  touch("A_sentence02.npy");
  touch("README.txt");
  io::PredictionSet ps = io::scan_predictions(dir.path.string());
  REQUIRE(ps.by_id.size() == 2);
  CHECK(ps.by_id.at("A_sentence01").size() == 2);
  CHECK(ps.ignored == std::vector<std::string>{"README.txt"});
  CHECK_THROWS_WITH(io::select_predictions(ps, ""), Contains("several conditions (X, Y)") && Contains("condition"));
  CHECK_THROWS_WITH(io::select_predictions(ps, "X"), Contains("A_sentence02") && Contains("no prediction for condition 'X'"));
  test::ScratchDir empty("pred-empty");
  CHECK_THROWS_WITH(io::scan_predictions(empty.path.string()), Contains("no predictions"));
}

TEST_CASE("prediction folders: _sample_<k> names, their order and their selection", "[io][predictions][samples]") {
  test::ScratchDir dir("pred-samples");
  auto touch = [&](const std::string& n) { std::ofstream(dir / n) << "x"; };
  for (const char* n : {"A_sentence01_sample_10.npy", "A_sentence01_sample_2.npy", "A_sentence01_sample_007.npy",
                        "A_sentence02_condition_X_sample_0.npy", "A_sentence02_condition_X_sample_1.npy",
                        "A_sentence02_condition_Y.npy", "A_sentence03.npy"})
    touch(n);
  io::PredictionSet ps = io::scan_predictions(dir.path.string());
  CHECK(ps.has_samples);
  REQUIRE(ps.by_id.size() == 3);
  const auto& one = ps.by_id.at("A_sentence01");
  REQUIRE(one.size() == 3);  // in the order of k, not of the file names
  CHECK(one[0].sample == 2);
  CHECK(one[1].sample == 7);
  CHECK(one[2].sample == 10);
  CHECK(one[0].condition.empty());
  const auto& two = ps.by_id.at("A_sentence02");
  REQUIRE(two.size() == 3);
  CHECK((two[0].condition == "X" && two[0].sample == 0 && two[1].condition == "X" && two[1].sample == 1));
  CHECK((two[2].condition == "Y" && two[2].sample == -1));
  CHECK(ps.by_id.at("A_sentence03").front().sample == -1);
  test::ScratchDir sub("pred-samples-x");
  for (const char* n : {"B_s1_condition_X_sample_3.npy", "B_s1_condition_X_sample_4.npy", "B_s2_condition_X_sample_4.npy"})
    std::ofstream(sub / n) << "x";
  io::PredictionSet px = io::scan_predictions(sub.path.string());
  // One file per sequence: several samples are never picked from silently.
  CHECK_THROWS_WITH(io::select_predictions(px, "X"), Contains("sequence 'B_s1' condition 'X' has several samples (3, 4)") &&
                                                         Contains("sample K"));
  const auto four = io::select_predictions(px, "X", 4);
  REQUIRE(four.size() == 2);
  CHECK((four[0].id == "B_s1" && four[0].sample == 4 && four[1].id == "B_s2"));
  CHECK_THROWS_WITH(io::select_predictions(px, "X", 3), Contains("sample") && Contains("sequence 'B_s2' condition 'X'") &&
                                                            Contains("has no sample 3 (has: 4)"));
  CHECK(io::select_condition(px, "").size() == 3);
  // FaceDiffuser's spelling only when asked for.
  test::ScratchDir fd("pred-samples-fd");
  for (const char* n : {"C_e37_condition_F2_1.npy", "C_e37_condition_F2_2.npy"}) std::ofstream(fd / n) << "x";
  io::PredictionSet plain = io::scan_predictions(fd.path.string());
  CHECK(!plain.has_samples);
  CHECK(plain.by_id.at("C_e37").front().condition == "F2_1");
  io::ScanOptions o;
  o.facediffuser_samples = true;
  io::PredictionSet fds = io::scan_predictions(fd.path.string(), o);
  REQUIRE(fds.by_id.at("C_e37").size() == 2);
  CHECK((fds.by_id.at("C_e37")[1].condition == "F2" && fds.by_id.at("C_e37")[1].sample == 2));
}

// Templates keep the file's precision (#14, item 8; #25, item 8): float64 in the pickle and the
// digits of a mesh template stay double in Template::positions_f64, float32 files widen exactly;
// `positions` is float32 as before.
TEST_CASE("templates: float64 pickles stay double, float32 sources widen exactly", "[io][dataset][precision]") {
  std::ifstream in(test::fixture("eval/fdd_f64/expected.json"));
  const auto exp = nlohmann::json::parse(in);
  io::LoadOptions opt;
  opt.load_audio = false;
  const Dataset d = io::load_dataset(test::fixture("eval/fdd_f64"), opt);
  REQUIRE(d.templates.size() == 2);
  for (const auto& [subject, first] : exp["templates_first"].items()) {
    INFO(subject);
    const Template& t = d.templates.at(subject);
    REQUIRE(t.positions_f64.size() == t.positions.size());
    REQUIRE(t.positions.size() == static_cast<size_t>(3 * t.vertices));
    for (size_t i = 0; i < 6; ++i) {
      CHECK(t.positions_f64[i] == first[i].get<double>());  // numpy's float64, bit for bit
      CHECK(t.positions[i] == static_cast<float>(first[i].get<double>()));  // rounded as before
      CHECK(static_cast<double>(t.positions[i]) != t.positions_f64[i]);  // the fixture uses all 53 bits
    }
  }
  const Dataset d32 = io::load_dataset(test::fixture("eval/fdd_f32_templates"), opt);
  for (const auto& [subject, t] : d32.templates) {
    INFO(subject);
    REQUIRE(t.positions_f64.size() == t.positions.size());
    CHECK(t.positions == d.templates.at(subject).positions);
    for (size_t i = 0; i < t.positions.size(); ++i) CHECK(t.positions_f64[i] == static_cast<double>(t.positions[i]));
  }
  io::LoadOptions ext;
  ext.data_fps = 25;
  const Dataset m = io::load_dataset(test::fixture("dataset/external/actor_a"), ext);
  const Template& mt = m.templates.at("actor_a");
  REQUIRE(mt.positions_f64.size() == mt.positions.size());
  // A mesh template keeps the digits of its text in double (as trimesh reads it), not their
  // float32 rounding: here the "v x y z" lines of template.obj, read with std::stod.
  std::vector<double> digits;
  std::ifstream obj(test::fixture("dataset/external/actor_a/template.obj"));
  for (std::string line; std::getline(obj, line);)
    if (line.rfind("v ", 0) == 0) {
      std::istringstream w(line.substr(2));
      for (std::string x; w >> x;) digits.push_back(std::stod(x));
    }
  REQUIRE(digits.size() == mt.positions_f64.size());
  size_t not_float32 = 0;
  for (size_t i = 0; i < mt.positions.size(); ++i) {
    CHECK(mt.positions_f64[i] == digits[i]);
    CHECK(mt.positions[i] == static_cast<float>(digits[i]));
    not_float32 += static_cast<double>(mt.positions[i]) != digits[i];
  }
  CHECK(not_float32 > 0);  // the file's 9 decimals are not all float32 values
}

TEST_CASE("store: a float64 template survives write_store and read_store unrounded", "[io][h5][precision]") {
  io::LoadOptions opt;
  opt.load_audio = false;
  const Dataset d = io::load_dataset(test::fixture("eval/fdd_f64"), opt);
  const Dataset d32 = io::load_dataset(test::fixture("eval/fdd_f32_templates"), opt);
  test::ScratchDir dir("store-f64");
  io::write_store((dir / "f64.h5"), d);
  io::write_store((dir / "f32.h5"), d32);
  const Dataset back = io::read_store((dir / "f64.h5"));
  const Dataset back32 = io::read_store((dir / "f32.h5"));
  for (const auto& [subject, t] : d.templates) {
    INFO(subject);
    CHECK(back.templates.at(subject).positions_f64 == t.positions_f64);
    CHECK(back.templates.at(subject).positions == t.positions);
    CHECK(back32.templates.at(subject).positions == d32.templates.at(subject).positions);
    CHECK(back32.templates.at(subject).positions_f64 == d32.templates.at(subject).positions_f64);
  }
  // The stored dtypes (libhdf5, via h5_summary): float64 only where the source had it.
  const auto s64 = io::h5_summary((dir / "f64.h5")).dump();
  const auto s32 = io::h5_summary((dir / "f32.h5")).dump();
  CHECK_THAT(s64, Contains("float64"));
  CHECK_THAT(s32, !Contains("float64"));
}

}  // namespace LIPBENCH_UNITY_ID
