#include <catch2/catch.hpp>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/dataset.hpp"
#include "io/predictions.hpp"
#include "test_util.hpp"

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
  CHECK_THROWS_WITH(io::load_dataset(root), Contains("--data-fps"));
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
  CHECK_THROWS_WITH(io::select_predictions(ps, ""), Contains("several conditions (X, Y)") && Contains("--condition"));
  CHECK_THROWS_WITH(io::select_predictions(ps, "X"), Contains("A_sentence02") && Contains("no prediction for condition 'X'"));
  test::ScratchDir empty("pred-empty");
  CHECK_THROWS_WITH(io::scan_predictions(empty.path.string()), Contains("no predictions"));
}
