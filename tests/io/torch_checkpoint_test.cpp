// PyTorch checkpoints written by Debian's torch.save (tools/fixtures/torch_fixtures.py): every
// tensor's dtype, shape and bytes against torch's own numpy() of it, zero-copy views into the map,
// the plain top-level entries, and one error per malformation.
#include "io/torch_checkpoint.hpp"

#include <catch2/catch.hpp>
#include <cstring>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/mapped_file.hpp"
#include "io/npz.hpp"
#include "io/zip_archive.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
using Catch::Contains;

namespace {

/// A fixture of tools/fixtures/torch_fixtures.py (written by make_fixtures); the test fails when it is missing.
std::string fx(const std::string& name) {
  const std::string p = test::fixture("torch/" + name);
  test::require_fixture(p);
  return p;
}

/// Every tensor of `ck` equals `<stem>.expected.npz` / `.json` byte for byte.
void check_against_torch(const TorchCheckpoint& ck, const std::string& stem) {
  const nlohmann::json e = test::read_json(fx(stem + ".expected.json"));
  const auto arrays = read_npz(fx(stem + ".expected.npz"));
  REQUIRE(!e["tensors"].empty());
  REQUIRE(ck.tensors().size() == e["tensors"].size());
  REQUIRE(arrays.size() == e["tensors"].size());
  CHECK(ck.state_dict_key() == e["state_dict_key"].get<std::string>());
  for (const auto& [name, et] : e["tensors"].items()) {
    INFO(stem << ": tensor " << name);
    REQUIRE(ck.contains(name));
    const TensorView& t = ck.at(name);
    CHECK(t.name == name);
    CHECK(t.dtype == et["dtype"].get<std::string>());
    CHECK(t.shape == et["shape"].get<std::vector<int64_t>>());
    const NdArray& a = arrays.at(name);
    CHECK(t.shape == a.shape);
    REQUIRE(t.nbytes == a.nbytes);
    REQUIRE(t.numel() == a.size());
    if (t.nbytes > 0) CHECK(std::memcmp(t.data, a.bytes, t.nbytes) == 0);
    if (t.dtype != "BF16" && t.dtype != "I64") {  // numpy converts the others to float exactly or as float() does
      const std::vector<float> got = t.to_float(), want = a.to_float();
      REQUIRE(got.size() == want.size());
      for (size_t i = 0; i < got.size(); ++i) CHECK(got[i] == want[i]);
    }
  }
}

bool inside(const TorchCheckpoint& ck, const void* p) {
  const auto* b = ck.map()->data();
  const auto* q = static_cast<const uint8_t*>(p);
  return q >= b && q < b + ck.map()->size();
}

}  // namespace

/// The bytes of a string literal, embedded NULs included (its length from the literal's type, so a
/// miscounted length cannot read past it).
template <size_t N>
std::string bytes(const char (&s)[N]) {
  return std::string(s, N - 1);
}

TEST_CASE("a bare state_dict written by torch.save is read with torch's values", "[io][torch]") {
  const TorchCheckpoint ck = TorchCheckpoint::open(fx("sd.pth"));
  REQUIRE(ck.tensors().size() >= 19);  // one per dtype, views, slices, expanded, scalar, empty, parameter
  check_against_torch(ck, "sd");
  CHECK(ck.archive_name() == test::read_json(fx("meta.json"))["archive"].get<std::string>());
  CHECK(ck.version() == 3);
  CHECK(ck.entries().empty());
  CHECK(ck.path() == fx("sd.pth"));

  // Zero-copy: a stored contiguous F32 tensor points into the mapped file, 4-byte aligned.
  const TensorView& w = ck.at("enc.weight");
  CHECK(inside(ck, w.data));
  REQUIRE(w.f32() != nullptr);
  CHECK(w.f32() == reinterpret_cast<const float*>(w.data));
  // Two slices of one storage are views at their offsets, 4 elements apart (offsets 2 and 6).
  const TensorView& a = ck.at("shared.a");
  const TensorView& b = ck.at("shared.b");
  CHECK(inside(ck, a.data));
  CHECK(b.data - a.data == 4 * 4);
  // The transposed and stride-2 tensors are copies (strided in the file).
  CHECK_FALSE(inside(ck, ck.at("proj.transposed").data));
  CHECK_FALSE(inside(ck, ck.at("shared.every_other").data));
  CHECK(ck.at("proj.transposed").shape == std::vector<int64_t>{4, 3});
  CHECK(ck.at("scale").shape.empty());
  CHECK(ck.at("scale").numel() == 1);
  CHECK(ck.at("scale").to_float()[0] == 2.5f);
  CHECK(ck.at("empty").numel() == 0);
  CHECK(ck.at("param").to_float() == std::vector<float>{1.5f, -2.0f, 0.25f});
  CHECK_FALSE(inside(ck, ck.at("expanded").data));
  CHECK(ck.at("expanded").to_float() == std::vector<float>{0, 1, 2, 0, 1, 2});
  CHECK(ck.zero_copy_count() == ck.tensors().size() - 3 - 1);  // all but the three strided ones and the empty one
}

TEST_CASE("pickle protocol 4 and a checkpoint saved on a GPU read the same", "[io][torch]") {
  check_against_torch(TorchCheckpoint::open(fx("sd_p4.pth")), "sd_p4");
  check_against_torch(TorchCheckpoint::open(fx("cuda.pth")), "cuda");
}

TEST_CASE("deflated storages are inflated into owned buffers with the same values", "[io][torch]") {
  const TorchCheckpoint ck = TorchCheckpoint::open(fx("deflated.pth"));
  check_against_torch(ck, "deflated");
  CHECK(ck.zero_copy_count() == 0);
  CHECK_FALSE(inside(ck, ck.at("enc.weight").data));
}

TEST_CASE("the views outlive the checkpoint object through owner()", "[io][torch]") {
  std::shared_ptr<const void> owner;
  TensorView t;
  {
    const TorchCheckpoint ck = TorchCheckpoint::open(fx("sd.pth"));
    owner = ck.owner();
    t = ck.at("proj.transposed");
  }
  const nlohmann::json e = test::read_json(fx("sd.expected.json"));
  const auto arrays = read_npz(fx("sd.expected.npz"));
  REQUIRE(t.nbytes == arrays.at("proj.transposed").nbytes);
  CHECK(std::memcmp(t.data, arrays.at("proj.transposed").bytes, t.nbytes) == 0);
}

TEST_CASE("a CodeTalker-style .pth.tar: state_dict, epoch and optimizer", "[io][torch]") {
  const TorchCheckpoint ck = TorchCheckpoint::open(fx("ckpt.pth.tar"));
  check_against_torch(ck, "ckpt");
  CHECK(ck.state_dict_key() == "state_dict");
  CHECK(ck.at("norm.num_batches_tracked").dtype == "I64");
  REQUIRE(ck.entries().size() == 2);
  CHECK(ck.entries()[0].first.as_str() == "epoch");
  CHECK(ck.entries()[0].second.as_int() == 3);
  CHECK(ck.entries()[1].first.as_str() == "optimizer");
  const PyValue& opt = ck.entries()[1].second;
  REQUIRE(opt.get("param_groups"));
  const PyValue& group = opt.get("param_groups")->as_list().at(0);
  CHECK(group.get("lr")->as_float() == 1e-3);
  CHECK(group.get("betas")->as_tuple().at(1).as_float() == 0.999);
  // Adam's moments are tensors outside the state dict: described, never read.
  const PyValue& state = opt.get("state")->as_dict().at(0).second;
  CHECK(state.get("exp_avg")->is_tensor());
  CHECK(state.get("exp_avg")->as_tensor().dtype == "F32");
}

TEST_CASE("a Lightning-style .ckpt: prefixed names, plain entries, opaque hyper-parameters", "[io][torch]") {
  const TorchCheckpoint ck = TorchCheckpoint::open(fx("lightning.ckpt"));
  check_against_torch(ck, "lightning");
  const nlohmann::json e = test::read_json(fx("lightning.expected.json"));
  auto entry = [&](const std::string& key) -> const PyValue* {
    for (const auto& [k, v] : ck.entries())
      if (k.is_str() && k.as_str() == key) return &v;
    return nullptr;
  };
  for (const auto& [k, v] : e["entries"].items()) {
    INFO(k);
    REQUIRE(entry(k));
    if (v.is_string()) CHECK(entry(k)->as_str() == v.get<std::string>());
    else CHECK(entry(k)->as_int() == v.get<int64_t>());
  }
  REQUIRE(entry("hyper_parameters"));
  const PyValue* args = entry("hyper_parameters")->get("args");
  REQUIRE(args);
  REQUIRE(args->is_object());
  CHECK(args->as_object().cls == "argparse.Namespace");
  CHECK(args->as_object().instance);
  CHECK(args->as_object().state.get("dataset")->as_str() == "vocaset");
  CHECK(args->as_object().state.get("feature_dim")->as_int() == 64);
  const PyValue* extra = entry("hyper_parameters")->get("extra");
  REQUIRE(extra);
  REQUIRE(extra->is_object());
  CHECK(extra->as_object().cls == "pytorch_lightning.utilities.parsing.AttributeDict");
  REQUIRE(extra->as_object().items.size() == 2);
  CHECK(extra->as_object().items[0].first.as_str() == "window");
  CHECK(extra->as_object().items[0].second.as_int() == 3);
  const PyValue* dir = entry("hyper_parameters")->get("data_dir");
  REQUIRE(dir);
  REQUIRE(dir->is_object());
  CHECK(dir->as_object().cls == "pathlib.PosixPath");
  CHECK(dir->as_object().state.as_tuple().back().as_str() == "vocaset");
  REQUIRE(entry("callbacks"));
  REQUIRE(entry("optimizer_states"));

  // The prefix helper: "model." removed gives the names of the plain state_dict.
  CHECK(common_name_prefix(ck.tensors()) == "model.");
  const auto stripped = strip_prefix(ck.tensors(), "model.");
  const TorchCheckpoint plain = TorchCheckpoint::open(fx("ckpt.pth.tar"));
  REQUIRE(stripped.size() == plain.tensors().size());
  for (const auto& [name, t] : plain.tensors()) {
    INFO(name);
    REQUIRE(stripped.count(name));
    CHECK(stripped.at(name).name == name);
    CHECK(stripped.at(name).nbytes == t.nbytes);
    CHECK(std::memcmp(stripped.at(name).data, t.data, t.nbytes) == 0);
  }
  CHECK(common_name_prefix(plain.tensors()) == "");
}

TEST_CASE("strip_prefix keeps other names and refuses a collision", "[io][torch]") {
  std::map<std::string, TensorView> t;
  t["model.a"].name = "model.a";
  t["b"].name = "b";
  const auto s = strip_prefix(t, "model.");
  CHECK(s.count("a") == 1);
  CHECK(s.count("b") == 1);
  t["a"].name = "a";
  CHECK_THROWS_WITH(strip_prefix(t, "model."), Contains("tensor 'a' appears twice"));
}

TEST_CASE("the plain pickle reader still refuses a torch data.pkl", "[io][torch][pickle]") {
  const ZipArchive z = ZipArchive::open(fx("sd.pth"));
  const std::string folder = test::read_json(fx("meta.json"))["archive"].get<std::string>();
  const ZipMember* m = z.find(folder + "/data.pkl");
  REQUIRE(m);
  const ZipData d = z.read(*m, size_t{1} << 30);
  const auto c = test::catch_error([&] { parse_pickle(d.data, d.size, "data.pkl"); });
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Contains("pickle refers to global 'collections.OrderedDict', which is not allowed"));
}

TEST_CASE("bad PyTorch checkpoints: one line naming the file and the problem", "[io][torch]") {
  const nlohmann::json bad = test::read_json(fx("bad.json"));
  REQUIRE(bad.size() >= 13);
  for (const auto& [file, want] : bad.items()) {
    INFO(file);
    const auto c = test::catch_error([&] { TorchCheckpoint::open(fx(file)); });
    CHECK((c.kind == "FormatError" || c.kind == "InputError"));
    CHECK_THAT(c.what, Contains(fx(file) + ": "));
    CHECK_THAT(c.what, Contains(want.get<std::string>()));
    CHECK(c.what.find('\n') == std::string::npos);
  }
  CHECK_THROWS_AS(TorchCheckpoint::open(fx("legacy.pth")), UnsupportedFormatError);
  CHECK_THROWS_AS(TorchCheckpoint::open(test::fixture("torch/no-such.pth")), NotFoundError);
}

TEST_CASE("is_torch_checkpoint tells torch files from other zips and pickles", "[io][torch]") {
  CHECK(is_torch_checkpoint(fx("sd.pth")));
  CHECK(is_torch_checkpoint(fx("lightning.ckpt")));
  CHECK(is_torch_checkpoint(fx("legacy.pth")));
  CHECK_FALSE(is_torch_checkpoint(fx("sd.expected.npz")));
  CHECK_FALSE(is_torch_checkpoint(fx("plain.pth")));
  CHECK_FALSE(is_torch_checkpoint(fx("garbage.pth")));
}

// ---- the unpickler's PyTorch mode on hand-written opcodes (what each one means: pickletools)
namespace {
PyValue torch_pickle(const std::string& bytes) {
  return parse_torch_pickle(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), "data.pkl");
}
std::string torch_error(const std::string& bytes) {
  return test::catch_error([&] { torch_pickle(bytes); }).what;
}
std::string plain_error(const std::string& bytes) {
  return test::catch_error([&] {
    parse_pickle(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), "x.pkl");
  }).what;
}
}  // namespace

TEST_CASE("PyTorch mode records other classes by name and never calls them", "[io][torch][pickle]") {
  // argparse.Namespace() via NEWOBJ, then BUILD {'a': 1}: an opaque object with that state
  const std::string ns = bytes("\x80\x02" "cargparse\nNamespace\n)\x81}X\x01\x00\x00\x00" "aK\x01sb.");
  const PyValue v = torch_pickle(ns);
  REQUIRE(v.is_object());
  CHECK(v.as_object().cls == "argparse.Namespace");
  CHECK(v.as_object().instance);
  CHECK(v.as_object().state.get("a")->as_int() == 1);
  // the plain reader refuses the same bytes, as before
  CHECK_THAT(plain_error(ns), Contains("pickle refers to global 'argparse.Namespace', which is not allowed"));
  // a bare global is a name, not an instance
  const PyValue g = torch_pickle("\x80\x02" "ctorch\nfloat32\n.");
  REQUIRE(g.is_object());
  CHECK(g.as_object().cls == "torch.float32");
  CHECK_FALSE(g.as_object().instance);
  // calling one (REDUCE) is refused, naming it
  CHECK_THAT(torch_error(bytes("\x80\x02" "cos\nsystem\nX\x02\x00\x00\x00ls\x85R.")),
             Contains("data.pkl: pickle calls 'os.system', which is not allowed"));
  // pathlib.PosixPath('data', 'x.wav'): a value class, recorded with its arguments, not called
  const PyValue path = torch_pickle(bytes("\x80\x02" "cpathlib\nPosixPath\nX\x04\x00\x00\x00" "dataX\x05\x00\x00\x00" "x.wav\x86R."));
  REQUIRE(path.is_object());
  CHECK(path.as_object().cls == "pathlib.PosixPath");
  CHECK(path.as_object().state.as_tuple().at(1).as_str() == "x.wav");
  // OrderedDict([(k, v)]) and torch.Size((2, 3))
  const PyValue od = torch_pickle(bytes("\x80\x02" "ccollections\nOrderedDict\n]X\x01\x00\x00\x00kK\x07\x86" "a\x85R."));
  REQUIRE(od.is_dict());
  CHECK(od.get("k")->as_int() == 7);
  const PyValue sz = torch_pickle("\x80\x02" "ctorch\nSize\nK\x02K\x03\x86\x85R.");
  REQUIRE(sz.as_tuple().size() == 2);
  CHECK(sz.as_tuple()[1].as_int() == 3);
}

TEST_CASE("PyTorch mode refuses storages it cannot type and inconsistent tensors", "[io][torch][pickle]") {
  const std::string pid_cfloat = bytes("\x80\x02(X\x07\x00\x00\x00storagectorch\nComplexFloatStorage\nX\x01\x00\x00\x00" "0X\x03\x00\x00\x00" "cpuK\x01tQ.");
  CHECK_THAT(torch_error(pid_cfloat), Contains("storage type 'torch.ComplexFloatStorage', which lipbench does not read"));
  // _rebuild_tensor_v2(storage(F32, 4), 0, (2, 2), (2,), False, OrderedDict()): size and stride disagree
  const std::string bad_stride = bytes("\x80\x02" "ctorch._utils\n_rebuild_tensor_v2\n"
      "((X\x07\x00\x00\x00storagectorch\nFloatStorage\nX\x01\x00\x00\x00" "0X\x03\x00\x00\x00" "cpuK\x04tQ"
      "K\x00K\x02K\x02\x86K\x02\x85\x89}tR.");
  CHECK_THAT(torch_error(bad_stride), Contains("REDUCE at byte 100: tensor size (2, 2) and stride (2,) have different lengths"));
  // the same with a good stride: a TorchTensorRef, nothing read yet
  std::string good = bad_stride;
  good.replace(good.find("K\x02\x85\x89"), 4, bytes("K\x02K\x01\x86\x89"));
  const PyValue t = torch_pickle(good);
  REQUIRE(t.is_tensor());
  CHECK(t.as_tensor().dtype == "F32");
  CHECK(t.as_tensor().storage_key == "0");
  CHECK(t.as_tensor().location == "cpu");
  CHECK(t.as_tensor().storage_numel == 4);
  CHECK(t.as_tensor().size == std::vector<int64_t>{2, 2});
  CHECK(t.as_tensor().stride == std::vector<int64_t>{2, 1});
  // persistent IDs stay refused outside PyTorch mode
  CHECK_THAT(plain_error(good), Contains("pickle refers to global 'torch._utils._rebuild_tensor_v2'"));
}

}  // namespace LIPBENCH_UNITY_ID
