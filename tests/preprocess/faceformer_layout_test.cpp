// Tests of `lipbench preprocess vocaset` (preprocess/faceformer_layout.hpp), run as a user runs it.
// The reference is tools/faceformer_process.py, a port of FaceFormer's vocaset/process_voca_data.py
// (numpy + pickle + wave); outputs are compared with numpy and Python's wave module.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "io/dataset_loader.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

namespace fs = std::filesystem;
using namespace lipbench;
using Catch::Contains;

namespace {

const std::string kPy = LIPBENCH_PYTHON;
const std::string kPort = std::string(LIPBENCH_SOURCE_DIR) + "/tools/faceformer_process.py";

void synth(const std::string& out, const std::string& preset = "tiny") {
  auto r = test::lipbench("synth --preset " + preset + " --out " + out + " -q");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
}

size_t lines(const std::string& s) { return static_cast<size_t>(std::count(s.begin(), s.end(), '\n')); }

// Reverses the insertion order of the first sequence's frame dict (written by Python 3's pickle,
// protocol 2), so that the pickle's iteration order differs from the frame numbers.
const char* kReverseScript = R"PY(
import pickle, sys
p = sys.argv[1] + "/subj_seq_to_idx.pkl"
d = pickle.load(open(p, "rb"))
sub = next(iter(d)); seq = next(iter(d[sub]))
d[sub][seq] = dict(reversed(list(d[sub][seq].items())))
pickle.dump(d, open(p, "wb"), protocol=2)
print(sub + "_" + seq)
)PY";

const char* kCompareScript = R"PY(
import filecmp, os, sys, wave, pickle
import numpy as np
raw, a, b, rev = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
fails = []
for sub in ["vertices_npy", "wav"]:
    fa = sorted(os.listdir(os.path.join(a, sub))); fb = sorted(os.listdir(os.path.join(b, sub)))
    if fa != fb: fails.append("%s file sets differ: %s vs %s" % (sub, fa, fb)); continue
    if not fa: fails.append("no files in " + sub)
    for f in fa:
        pa, pb = os.path.join(a, sub, f), os.path.join(b, sub, f)
        if sub == "vertices_npy":
            x, y = np.load(pa), np.load(pb)
            if x.dtype != y.dtype or x.shape != y.shape or not np.array_equal(x, y):
                fails.append("%s: %s %s vs %s %s" % (f, x.dtype, x.shape, y.dtype, y.shape))
            if x.dtype != np.float32 or x.ndim != 2: fails.append("%s: not (T, V*3) float32" % f)
        else:
            wa, wb = wave.open(pa), wave.open(pb)
            if wa.getparams() != wb.getparams(): fails.append("%s: %s vs %s" % (f, wa.getparams(), wb.getparams()))
            if wa.readframes(wa.getnframes()) != wb.readframes(wb.getnframes()): fails.append(f + ": samples differ")
            if wa.getsampwidth() != 2 or wa.getnchannels() != 1: fails.append(f + ": not 16-bit mono")
# the wav samples are the pickle's int16 samples at its sample rate
audio = pickle.load(open(os.path.join(raw, "raw_audio_fixed.pkl"), "rb"), encoding="latin1")
for sub in audio:
    for seq in audio[sub]:
        w = wave.open(os.path.join(a, "wav", sub + "_" + seq + ".wav"))
        s = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        if w.getframerate() != audio[sub][seq]["sample_rate"] or not np.array_equal(s, audio[sub][seq]["audio"]):
            fails.append(sub + "_" + seq + ".wav differs from raw_audio_fixed.pkl")
# the reordered sequence follows the pickle's iteration order, not the frame numbers
idx = pickle.load(open(os.path.join(raw, "subj_seq_to_idx.pkl"), "rb"))
verts = np.load(os.path.join(raw, "data_verts.npy"), mmap_mode="r")
sub, seq = [(s, q) for s in idx for q in idx[s] if s + "_" + q == rev][0]
items = list(idx[sub][seq].items())
x = np.load(os.path.join(a, "vertices_npy", rev + ".npy"))
in_order = verts[[r for _, r in items]].reshape(len(items), -1)
by_frame = verts[[r for _, r in sorted(items)]].reshape(len(items), -1)
if not np.array_equal(x, in_order): fails.append("reordered sequence does not follow the pickle's order")
if np.array_equal(x, by_frame): fails.append("reordered sequence is in frame order")
# side files are exact copies
names = sorted(os.listdir(a))
expected = sorted(["vertices_npy", "wav", "templates.pkl", "masks.pkl", "regions.json", "splits.json",
                   "template.ply", "phonemes.json", "synth.json"])
if names != expected: fails.append("top level %s, expected %s" % (names, expected))
for f in names:
    if f not in ("vertices_npy", "wav") and not filecmp.cmp(os.path.join(raw, f), os.path.join(a, f), shallow=False):
        fails.append(f + " is not a byte copy")
print("\n".join(fails))
sys.exit(1 if fails else 0)
)PY";

// Writes broken variants of a raw folder: argv[1] raw dir, argv[2] kind.
const char* kBreakScript = R"PY(
import pickle, sys, os
import numpy as np
raw, kind = sys.argv[1], sys.argv[2]
idx_p = os.path.join(raw, "subj_seq_to_idx.pkl"); aud_p = os.path.join(raw, "raw_audio_fixed.pkl")
if kind == "row_out_of_range":
    d = pickle.load(open(idx_p, "rb"))
    sub = next(iter(d)); seq = next(iter(d[sub])); fr = next(iter(d[sub][seq]))
    d[sub][seq][fr] = 10 ** 9
    pickle.dump(d, open(idx_p, "wb"), protocol=2)
elif kind == "float_audio":
    d = pickle.load(open(aud_p, "rb"), encoding="latin1")
    sub = next(iter(d)); seq = next(iter(d[sub]))
    d[sub][seq]["audio"] = d[sub][seq]["audio"].astype(np.float32)
    pickle.dump(d, open(aud_p, "wb"), protocol=2)
elif kind == "hostile":
    open(idx_p, "wb").write(b"cos\nsystem\n(S'echo pwned'\ntR.")
elif kind == "slash_name":
    d = pickle.load(open(idx_p, "rb"))
    sub = next(iter(d))
    d["../evil"] = d.pop(sub)
    pickle.dump(d, open(idx_p, "wb"), protocol=2)
elif kind == "verts_float64":
    v = np.load(os.path.join(raw, "data_verts.npy"))
    np.save(os.path.join(raw, "data_verts.npy"), v.astype(np.float64))
elif kind == "nan":
    v = np.load(os.path.join(raw, "data_verts.npy"))
    v[3, 5, 1] = np.nan
    np.save(os.path.join(raw, "data_verts.npy"), v)
else:
    raise SystemExit("unknown kind " + kind)
)PY";

}  // namespace

TEST_CASE("preprocess vocaset writes what FaceFormer's process script writes", "[preprocess][faceformer]") {
  test::ScratchDir dir("ff");
  synth(dir / "raw");
  // make one sequence's frame dict iterate out of frame order
  { std::ofstream(dir / "rev.py") << kReverseScript; }
  auto rv = test::run(kPy + " " + (dir / "rev.py") + " " + (dir / "raw"));
  REQUIRE(rv.exit_code == 0);
  std::string reversed = rv.out.substr(0, rv.out.find('\n'));

  auto r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ours"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.empty());
  CHECK_THAT(r.out, Contains("8 vertex sequences") && Contains("8 wavs"));
  auto p = test::run(kPy + " " + kPort + " --raw " + (dir / "raw") + " --out " + (dir / "port"));
  INFO(p.err);
  REQUIRE(p.exit_code == 0);
  test::run_python_check(dir, kCompareScript, (dir / "raw") + " " + (dir / "ours") + " " + (dir / "port") + " " + reversed);
  CHECK(!test::has_temp_sibling(dir.path / "ours"));
}

TEST_CASE("the FaceFormer-layout output loads as the same dataset as the raw folder", "[preprocess][faceformer]") {
  test::ScratchDir dir("ff-load");
  synth(dir / "raw");
  auto r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "ff") + " -q");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.empty());
  io::LoadOptions lo;
  lo.load_audio = true;
  Dataset a = io::load_dataset(dir / "raw", lo), b = io::load_dataset(dir / "ff", lo);
  CHECK(b.layout == "faceformer");
  CHECK(b.fps == 60);
  REQUIRE(!a.sequences.empty());  // else the comparison below checks nothing
  REQUIRE(a.sequences.size() == b.sequences.size());
  for (const auto& [id, s] : a.sequences) {
    INFO(id);
    REQUIRE(b.sequences.count(id));
    const Sequence& q = b.sequences.at(id);
    REQUIRE(q.vertices.frames == s.vertices.frames);
    REQUIRE(q.vertices.vertices == s.vertices.vertices);
    CHECK(q.vertices.to_vector() == s.vertices.to_vector());
    CHECK(q.sample_rate == s.sample_rate);
    CHECK(q.audio == s.audio);
  }
  CHECK(b.templates.size() == a.templates.size());
  CHECK(b.regions.size() == a.regions.size());
  CHECK(b.lip_pair.has_value());
  CHECK(b.faces.size() == a.faces.size());
  CHECK(b.splits == a.splits);
}

TEST_CASE("preprocess vocaset: a missing raw file is one line naming it, and nothing is left", "[preprocess][faceformer]") {
  test::ScratchDir dir("ff-missing");
  synth(dir / "raw");
  for (const char* name : {"data_verts.npy", "subj_seq_to_idx.pkl", "raw_audio_fixed.pkl", "templates.pkl"}) {
    INFO(name);
    const fs::path raw = dir.path / (std::string("raw-") + name);
    fs::copy(dir.path / "raw", raw, fs::copy_options::recursive);
    fs::remove(raw / name);
    const fs::path out = dir.path / (std::string("out-") + name);
    auto r = test::lipbench("preprocess vocaset --raw " + raw.string() + " --out " + out.string());
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains((raw / name).string()) && Contains("missing"));
    CHECK(lines(r.err) == 1);
    CHECK(!fs::exists(out));
    CHECK(!test::has_temp_sibling(out));
  }
  auto r = test::lipbench("preprocess vocaset --raw " + (dir / "nope") + " --out " + (dir / "o"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(dir / "nope"));
}

TEST_CASE("preprocess vocaset: garbled raw files are one line naming the file and the problem", "[preprocess][faceformer]") {
  test::ScratchDir dir("ff-garbled");
  synth(dir / "raw");
  struct Case {
    std::string kind, file, reason;
  };
  const std::vector<Case> cases = {
      {"garbage_npy", "data_verts.npy", "npy"},
      {"truncated_npy", "data_verts.npy", ""},
      {"garbage_pkl", "subj_seq_to_idx.pkl", ""},
      {"garbage_templates", "templates.pkl", ""},
      {"row_out_of_range", "subj_seq_to_idx.pkl", "outside data_verts.npy"},
      {"float_audio", "raw_audio_fixed.pkl", "expected int16"},
      {"hostile", "subj_seq_to_idx.pkl", "not allowed"},
      {"slash_name", "subj_seq_to_idx.pkl", "cannot be used in a file name"},
      {"verts_float64", "data_verts.npy", "float32"},
      {"nan", "data_verts.npy", "NaN"},
  };
  { std::ofstream(dir / "break.py") << kBreakScript; }
  for (const Case& c : cases) {
    INFO(c.kind);
    const fs::path raw = dir.path / ("raw-" + c.kind);
    fs::copy(dir.path / "raw", raw, fs::copy_options::recursive);
    if (c.kind == "garbage_npy" || c.kind == "garbage_pkl" || c.kind == "garbage_templates") {
      std::ofstream(raw / c.file, std::ios::binary | std::ios::trunc) << "this is not a file of that kind\n";
    } else if (c.kind == "truncated_npy") {
      fs::resize_file(raw / c.file, fs::file_size(raw / c.file) / 2);
    } else {
      auto b = test::run(kPy + " " + (dir / "break.py") + " " + raw.string() + " " + c.kind);
      INFO(b.err);
      REQUIRE(b.exit_code == 0);
    }
    const fs::path out = dir.path / ("out-" + c.kind);
    auto r = test::lipbench("preprocess vocaset --raw " + raw.string() + " --out " + out.string());
    INFO(r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains((raw / c.file).string() + ":") && Contains(c.reason));
    CHECK(lines(r.err) == 1);
    CHECK(!fs::exists(out));
    CHECK(!test::has_temp_sibling(out));
    CHECK(!fs::exists(dir.path / "evil"));
  }
}

TEST_CASE("preprocess vocaset: refuses a non-empty output unless --force, and never replaces the input", "[preprocess][faceformer]") {
  test::ScratchDir dir("ff-force");
  synth(dir / "raw");
  fs::create_directories(dir.path / "out");
  { std::ofstream(dir / "out/keep.txt") << "mine"; }
  auto r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "out"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(dir / "out") && Contains("not empty"));
  CHECK(fs::exists(dir.path / "out/keep.txt"));
  CHECK(!test::has_temp_sibling(dir.path / "out"));
  r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "out") + " --force -q");
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(!fs::exists(dir.path / "out/keep.txt"));
  CHECK(fs::exists(dir.path / "out/vertices_npy"));
  // an empty existing folder is fine without --force
  fs::create_directories(dir.path / "empty");
  CHECK(test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "empty") + " -q").exit_code == 0);
  // a trailing slash names the folder itself
  r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + (dir / "slash/") + " -q");
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(fs::exists(dir.path / "slash/vertices_npy"));
  CHECK(!test::has_temp_sibling(dir.path / "slash"));
  // the raw folder itself (or a folder containing it) is refused even with --force
  for (const std::string& out : {dir / "raw", dir.path.string()}) {
    r = test::lipbench("preprocess vocaset --raw " + (dir / "raw") + " --out " + out + " --force");
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("raw folder"));
    CHECK(fs::exists(dir.path / "raw/data_verts.npy"));
  }
}

TEST_CASE("preprocess vocaset: Ctrl-C leaves nothing behind", "[preprocess][faceformer][slow]") {
  test::ScratchDir dir("ff-int");
  synth(dir / "raw", "mini");
  // Freeze the process once its temporary folder exists, then interrupt it: the interruption is
  // certain to land mid-run. Retried when the process finished before it could be frozen.
  const std::string script = R"SH(
B="$1"; R="$2"; O="$3"
"$B" preprocess vocaset --raw "$R" --out "$O" & pid=$!
caught=0
for i in $(seq 1 5000); do
  if ls -d "$O".tmp-* >/dev/null 2>&1; then kill -STOP $pid; break; fi
  if ! kill -0 $pid 2>/dev/null; then break; fi
done
if ls -d "$O".tmp-* >/dev/null 2>&1 && [ ! -e "$O" ]; then caught=1; kill -INT $pid; fi
kill -CONT $pid 2>/dev/null
wait $pid; rc=$?
echo "$caught $rc"
)SH";
  { std::ofstream(dir / "int.sh") << script; }
  bool caught = false;
  for (int attempt = 0; attempt < 5 && !caught; ++attempt) {
    const fs::path out = dir.path / ("out" + std::to_string(attempt));
    auto r = test::run("bash " + (dir / "int.sh") + " " + LIPBENCH_BIN + " " + (dir / "raw") + " " + out.string());
    INFO(r.out << r.err);
    int c = -1, rc = -1;
    std::istringstream(r.out) >> c >> rc;
    if (c == 1 && rc != 0) {
      caught = true;
      CHECK(rc == 130);
      CHECK_THAT(r.err, Contains("interrupted"));
      CHECK(!fs::exists(out));
      CHECK(!test::has_temp_sibling(out));
    } else {
      CHECK(rc == 0);  // finished before the interruption: then the output is complete
      CHECK(fs::exists(out / "vertices_npy"));
    }
  }
  CHECK(caught);
}

}  // namespace LIPBENCH_UNITY_ID
