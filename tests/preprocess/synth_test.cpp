// Tests of `lipbench synth` (preprocess/synth.hpp): the generated layout is checked by Python's
// numpy and pickle (as FaceFormer's process script loads VOCASET), the mesh by topological
// invariants, the animation by properties of the phoneme timeline, and determinism by sha256.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "preprocess/synth.hpp"
#include "reliability/reliability_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

namespace fs = std::filesystem;
using namespace lipbench;
using namespace lipbench::preprocess;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string file_sha(const std::string& path) {
  const std::string s = slurp(path);
  return sha256_hex(s.data(), s.size());
}

std::map<std::string, std::string> folder_shas(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out[e.path().filename().string()] = file_sha(e.path().string());
  return out;
}

// The checker: Debian's numpy + pickle(encoding='latin1'), independent of lipbench's readers.
const char* kCheckScript = R"PY(
import io, json, pickle, struct, sys
import numpy as np

d = sys.argv[1]
fails = []
def check(cond, what):
    if not cond:
        fails.append(what)

raw = open(d + '/data_verts.npy', 'rb').read(256)
V = np.load(d + '/data_verts.npy', mmap_mode='r')
check(V.dtype == np.dtype('<f4') and V.ndim == 3 and V.shape[2] == 3 and V.flags['C_CONTIGUOUS'], 'data_verts dtype/shape %s %s' % (V.dtype, V.shape))
N, NV = V.shape[0], V.shape[1]
hdr = io.BytesIO()
np.lib.format.write_array_header_1_0(hdr, {'descr': '<f4', 'fortran_order': False, 'shape': (N, NV, 3)})
check(raw.startswith(hdr.getvalue()), 'npy header differs from numpy\'s')
check(np.isfinite(np.asarray(V[::7])).all(), 'non-finite vertices')

def load(name):
    with open(d + '/' + name, 'rb') as f:
        return pickle.load(f, encoding='latin1')
idx, aud, tp, masks = load('subj_seq_to_idx.pkl'), load('raw_audio_fixed.pkl'), load('templates.pkl'), load('masks.pkl')
reg = json.load(open(d + '/regions.json'))
ph = json.load(open(d + '/phonemes.json'))
syn = json.load(open(d + '/synth.json'))
splits = json.load(open(d + '/splits.json'))

used = np.zeros(N, bool)
for s, sents in idx.items():
    check(isinstance(s, str) and s.startswith('SynthTalk_') and s.endswith('_TA'), 'subject name %r' % s)
    for q, fr in sents.items():
        check(isinstance(q, str) and q.startswith('sentence') and len(q) == 10, 'sentence name %r' % q)
        keys = sorted(fr)
        check(all(isinstance(k, int) for k in keys) and all(isinstance(fr[k], int) for k in keys), 'non-int frame/row %s %s' % (s, q))
        check(keys == list(range(len(keys))), 'frames of %s %s not 0..T-1' % (s, q))
        rows = np.array([fr[k] for k in keys])
        check(rows.min() >= 0 and rows.max() < N, 'row out of range %s %s' % (s, q))
        check((np.diff(rows) == 1).all(), 'rows of %s %s not consecutive' % (s, q))
        check(not used[rows].any(), 'rows of %s %s overlap another sequence' % (s, q))
        used[rows] = True
        a = aud[s][q]
        check(a['audio'].dtype == np.int16 and a['audio'].ndim == 1, 'audio dtype %s %s' % (s, q))
        check(a['sample_rate'] == 22050, 'sample rate %r' % a['sample_rate'])
        dur = len(a['audio']) / a['sample_rate']
        check(len(rows) == int(round(dur * 60)), 'frames %d vs audio %.3f s for %s %s' % (len(rows), dur, s, q))
        check(1.9 <= dur <= 5.1, 'duration %.2f s of %s %s' % (dur, s, q))
        check(np.abs(a['audio'].astype(np.int64)).max() > 1000, 'silent audio %s %s' % (s, q))
        info = ph['sequences'][s + '_' + q]
        check(info['frames'] == len(rows) and info['first_row'] == rows[0] and info['samples'] == len(a['audio']), 'phonemes.json disagrees for %s %s' % (s, q))
        check(len(info['phonemes']) > 5 and all(0 <= p['start'] <= p['end'] <= dur + 1e-6 for p in info['phonemes']), 'phoneme times of %s %s' % (s, q))
check(used.all(), 'rows of data_verts not listed in subj_seq_to_idx')
check(sorted(aud) == sorted(idx) and sorted(tp) == sorted(idx), 'subjects differ between pickles')

for s, t in tp.items():
    check(t.shape == (NV, 3) and t.dtype == np.float64 and np.isfinite(t).all(), 'template of %s' % s)
    h = t[:, 1].max() - t[:, 1].min()
    check(0.15 < h < 0.25, 'head height %.3f m of %s' % (h, s))
ts = list(tp.values())
check(np.abs(ts[0] - ts[1]).max() > 1e-3, 'templates of two subjects are the same')

for name in ('lips', 'face', 'forehead', 'eye_region', 'nose'):
    check(name in masks, 'mask %s missing' % name)
for name, m in masks.items():
    check(m.dtype == np.int64 and m.ndim == 1 and len(m) > 0 and m.min() >= 0 and m.max() < NV, 'mask %s' % name)
    check(sorted(reg['regions'][name]) == sorted(m.tolist()), 'regions.json and masks.pkl differ for %s' % name)
u, l = reg['lip_pair']['upper'], reg['lip_pair']['lower']
check(0 <= u < NV and 0 <= l < NV and u != l, 'lip pair %r' % reg['lip_pair'])
check(u in masks['lips'] and l in masks['lips'], 'lip pair not in lips')
t0 = ts[0]
check(t0[u, 1] > t0[l, 1] and abs(t0[u, 0]) < 1e-9 and abs(t0[l, 0]) < 1e-9, 'lip pair is not the upper/lower midpoint')
check(0 < t0[u, 1] - t0[l, 1] < 0.003, 'rest lip gap %.4f m' % (t0[u, 1] - t0[l, 1]))

ply = open(d + '/template.ply', 'rb').read()
hend = ply.index(b'end_header\n') + len(b'end_header\n')
header = ply[:hend].decode()
check('element vertex %d' % NV in header, 'template.ply vertex count')
check('element face %d' % syn['faces'] in header, 'template.ply face count')

for split in ('train', 'val', 'test', 'adapt'):
    check(split in splits and set(splits[split]['subjects']) <= set(idx) and len(splits[split]['sentences']) == 2, 'split %s' % split)
for sp in ('train', 'val', 'test'):
    for s in splits[sp]['subjects']:
        check(syn['subjects'][s]['split'] == sp, 'split of %s' % s)
    a, b = splits[sp]['sentences']
    for s in splits[sp]['subjects']:
        for n in range(a, b + 1):
            check('sentence%02d' % n in idx[s], '%s has no sentence%02d for split %s' % (s, n, sp))

# Lip distance at the phoneme timeline: nearly closed at p/b/m, open at open vowels.
closed, opened = [], []
asym = {}
lips = masks['lips']
for sid, info in ph['sequences'].items():
    s = info['subject']
    X = np.asarray(V[info['first_row']:info['first_row'] + info['frames']], np.float64)
    ld = np.linalg.norm(X[:, u] - X[:, l], axis=1)
    for p in info['phonemes']:
        f = int(round(0.5 * (p['start'] + p['end']) * 60))
        if f >= len(ld):
            continue
        if p['phoneme'] in ('p', 'b', 'm'):
            closed.append(ld[f])
        if p['phoneme'] in ('a', 'aa', 'A:', 'aI', 'aU', 'A@'):
            opened.append(ld[f])
    check(ld[0] < 0.003 and ld[-1] < 0.003, 'mouth not at rest at the ends of %s' % sid)
    dv = np.linalg.norm(np.diff(X[:, lips], axis=0), axis=2).max()
    check(dv < 0.006, 'lip vertex jumps %.4f m between frames in %s (not smooth)' % (dv, sid))
    D = np.linalg.norm(X[:, lips] - tp[s][lips], axis=2).mean(0)
    x = tp[s][lips, 0]
    L, R = D[x > 0.004].mean(), D[x < -0.004].mean()
    asym.setdefault(s, []).append((L - R) / (L + R))
check(len(closed) >= 5 and len(opened) >= 5, 'too few bilabials %d / open vowels %d' % (len(closed), len(opened)))
mc, mo = np.median(closed), np.median(opened)
print('lip distance median at p/b/m %.2f mm, at open vowels %.2f mm (%d, %d)' % (mc * 1e3, mo * 1e3, len(closed), len(opened)))
check(mc < 0.0015, 'median lip distance at p/b/m %.2f mm' % (mc * 1e3))
check(mo > 0.005, 'median lip distance at open vowels %.2f mm' % (mo * 1e3))
check(np.percentile(closed, 90) < 0.5 * mo, 'p/b/m not clearly more closed than open vowels')
idxs = {s: float(np.mean(v)) for s, v in asym.items()}
print('left-right asymmetry index per subject', {s: round(v, 3) for s, v in idxs.items()})
check(max(idxs.values()) - min(idxs.values()) > 0.03, 'subjects do not differ in asymmetry: %r' % idxs)
for s, v in idxs.items():
    a = syn['subjects'][s]['style']['asymmetry']
    if abs(a) > 0.5:
        check(v * a > 0, 'asymmetry %.2f of %s does not show: index %.3f' % (a, s, v))

if fails:
    print('FAILED:\n' + '\n'.join(fails))
    sys.exit(1)
print('ok')
)PY";

/// A tiny dataset generated once per test process through the CLI.
const fs::path& tiny_dataset() {
  static test::ScratchDir dir("synth");
  static bool made = false;
  if (!made) {
    auto r = test::lipbench("synth --preset tiny --seed 5 --out " + (dir / "tiny"));
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    made = true;
  }
  static const fs::path p = dir.path / "tiny";
  return p;
}

struct Edge {
  int32_t a, b;
  bool operator<(const Edge& o) const { return a != o.a ? a < o.a : b < o.b; }
};

}  // namespace

TEST_CASE("synth tiny: the layout loads with numpy and pickle and is consistent", "[synth]") {
  const fs::path& d = tiny_dataset();
  for (const char* f : {"data_verts.npy", "subj_seq_to_idx.pkl", "raw_audio_fixed.pkl", "templates.pkl", "masks.pkl",
                        "regions.json", "template.ply", "splits.json", "phonemes.json", "synth.json"})
    CHECK(fs::is_regular_file(d / f));
  test::ScratchDir tmp("synth-py");
  {
    std::ofstream(tmp / "check.py") << kCheckScript;
  }
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + (tmp / "check.py") + " " + d.string());
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("ok") != std::string::npos);
}

TEST_CASE("synth: same seed gives byte-identical files for any thread count, another seed differs", "[synth]") {
  const fs::path& d = tiny_dataset();
  test::ScratchDir tmp("synth-det");
  auto a = test::lipbench("synth --preset tiny --seed 5 --threads 1 -q --out " + (tmp / "a"));
  auto b = test::lipbench("synth --preset tiny --seed 6 --threads 2 -q --out " + (tmp / "b"));
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  const auto h0 = folder_shas(d), ha = folder_shas(tmp.path / "a"), hb = folder_shas(tmp.path / "b");
  CHECK(h0.size() == 10);
  CHECK(h0 == ha);
  CHECK(hb.at("data_verts.npy") != h0.at("data_verts.npy"));
  CHECK(hb.at("templates.pkl") != h0.at("templates.pkl"));
  CHECK(hb.at("raw_audio_fixed.pkl") != h0.at("raw_audio_fixed.pkl"));
  CHECK(hb.at("template.ply") == h0.at("template.ply"));  // the mean head does not depend on the seed
}

TEST_CASE("synth CLI: bad preset, non-empty output folder, --force", "[synth]") {
  test::ScratchDir tmp("synth-cli");
  auto r = test::lipbench("synth --preset huge --out " + (tmp / "x"));
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--preset") != std::string::npos);
  CHECK(r.err.find("huge") != std::string::npos);
  CHECK_FALSE(fs::exists(tmp.path / "x"));

  fs::create_directories(tmp.path / "full");
  std::ofstream(tmp / "full/keep.txt") << "mine";
  r = test::lipbench("synth --preset tiny --out " + (tmp / "full"));
  CHECK(r.exit_code == 2);
  CHECK(r.err.find(tmp / "full") != std::string::npos);
  CHECK(r.err.find("not empty") != std::string::npos);
  CHECK(fs::exists(tmp.path / "full/keep.txt"));

  r = test::lipbench("synth --preset tiny -q --force --out " + (tmp / "full"));
  CHECK(r.exit_code == 0);
  CHECK(r.out.empty());
  CHECK_FALSE(fs::exists(tmp.path / "full/keep.txt"));
  CHECK(fs::exists(tmp.path / "full/data_verts.npy"));

  fs::create_directories(tmp.path / "empty");
  r = test::lipbench("synth --preset tiny --out " + (tmp / "empty"));
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("4 subjects, 8 sequences") != std::string::npos);
  CHECK(fs::exists(tmp.path / "empty/splits.json"));
  CHECK_FALSE(test::has_temp_sibling(tmp.path / "empty"));

  r = test::lipbench("synth --preset tiny --threads -1 --out " + (tmp / "neg"));
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--threads") != std::string::npos);
}

TEST_CASE("synth: an interrupted run leaves no output folder", "[synth]") {
  test::ScratchDir tmp("synth-int");
  const std::string out = tmp / "big";
  // The full preset runs for many seconds. "Mid-work" is an event, not a sleep: stderr is a
  // pseudo-terminal, so synth draws its progress bars, and SIGINT is sent once the speech bar shows
  // that a sequence is done. Exit 130 rather than 0 then proves it arrived before the result was committed.
  auto c = test::rel::spawn({"synth", "--preset", "full", "--out", out});
  const bool mid_work = c->wait_for(test::rel::progress_at_least("synth: speech", 1), 120);
  INFO("stderr: " << c->err);
  REQUIRE(mid_work);
  REQUIRE(::kill(c->pid, SIGINT) == 0);
  const int code = c->finish(60);
  INFO("exit " << code << "; stderr: " << c->err);
  CHECK(code == 130);
  CHECK_THAT(c->err, Catch::Contains("interrupted"));
  CHECK_FALSE(fs::exists(out));
  CHECK_FALSE(test::has_temp_sibling(out));
}

TEST_CASE("synth presets: sizes and split rules of the issue", "[synth]") {
  const SynthPreset mini = synth_preset("mini"), full = synth_preset("full"), tiny = synth_preset("tiny");
  auto count = [](const SynthPreset& p, const std::string& split) {
    for (const auto& g : p.groups)
      if (g.split == split) return std::make_pair(g.subjects, static_cast<int>(g.sentences.size()));
    return std::make_pair(0, 0);
  };
  CHECK(count(mini, "train") == std::make_pair(4, 10));
  CHECK(count(mini, "val") == std::make_pair(1, 5));
  CHECK(count(mini, "test") == std::make_pair(1, 28));
  CHECK(count(full, "train") == std::make_pair(8, 40));
  CHECK(count(full, "val") == std::make_pair(2, 40));
  CHECK(count(full, "test") == std::make_pair(2, 40));
  CHECK(count(tiny, "train") == std::make_pair(2, 2));
  CHECK(count(tiny, "test") == std::make_pair(1, 3));
  CHECK(full.vertices == 5023);
  CHECK(full.split_sentences.at("val") == std::array<int, 2>{21, 40});
  CHECK(mini.split_sentences.at("test") == std::array<int, 2>{21, 26});
  CHECK(mini.split_sentences.at("adapt") == std::array<int, 2>{1, 20});
  CHECK(mini.split_sentences.at("adapt_val") == std::array<int, 2>{27, 28});
  CHECK_FALSE(full.split_sentences.count("adapt_val"));  // VOCASET's rule: sentences 19 and 20
  CHECK_THROWS_AS(synth_preset("medium"), InputError);
  CHECK(harvard_sentences().size() >= 40);
}

TEST_CASE("head mesh: exact vertex counts, a manifold surface with a neck hole and a mouth slit", "[synth]") {
  for (int64_t V : {400, 1000, 5023}) {
    INFO("V = " << V);
    const HeadTopology t = make_head_topology(V);
    REQUIRE(t.vertices == V);
    REQUIRE(static_cast<int64_t>(t.theta.size()) == V);
    std::map<Edge, int> directed;
    std::set<int32_t> used;
    for (const auto& f : t.faces) {
      for (int k = 0; k < 3; ++k) {
        REQUIRE(f[static_cast<size_t>(k)] >= 0);
        REQUIRE(f[static_cast<size_t>(k)] < V);
        used.insert(f[static_cast<size_t>(k)]);
        ++directed[{f[static_cast<size_t>(k)], f[static_cast<size_t>((k + 1) % 3)]}];
      }
    }
    CHECK(static_cast<int64_t>(used.size()) == V);  // no isolated vertex
    // Consistent orientation: every directed edge once; boundary edges have no reverse twin.
    std::map<int32_t, int32_t> boundary_next;
    int64_t undirected = 0;
    bool oriented = true;
    for (const auto& [e, n] : directed) {
      if (n != 1) oriented = false;
      if (!directed.count({e.b, e.a})) boundary_next[e.a] = e.b;
      if (e.a < e.b || !directed.count({e.b, e.a})) ++undirected;
    }
    CHECK(oriented);
    // Euler characteristic of a sphere with two holes (neck, mouth) is 0; two boundary loops.
    CHECK(V - undirected + static_cast<int64_t>(t.faces.size()) == 0);
    std::set<int32_t> seen;
    int loops = 0;
    bool lip_on_boundary = false;
    for (const auto& [start, next] : boundary_next) {
      if (seen.count(start)) continue;
      ++loops;
      int32_t v = start;
      while (!seen.count(v)) {
        seen.insert(v);
        if (v == t.lip_pair.upper || v == t.lip_pair.lower) lip_on_boundary = true;
        v = boundary_next.at(v);
      }
    }
    CHECK(loops == 2);
    CHECK(lip_on_boundary);
    CHECK(t.lip_pair.upper != t.lip_pair.lower);
    CHECK(t.theta[static_cast<size_t>(t.lip_pair.upper)] == t.theta[static_cast<size_t>(t.lip_pair.lower)]);
    CHECK(t.phi[static_cast<size_t>(t.lip_pair.upper)] == 0.0);

    const auto tmpl = head_template(t, HeadShape{});
    double ymin = 1, ymax = -1;
    for (int64_t v = 0; v < V; ++v) {
      ymin = std::min(ymin, tmpl[static_cast<size_t>(v) * 3 + 1]);
      ymax = std::max(ymax, tmpl[static_cast<size_t>(v) * 3 + 1]);
    }
    CHECK(ymax - ymin > 0.18);
    CHECK(ymax - ymin < 0.23);
    const auto regions = head_regions(t);
    for (const char* name : {"lips", "face", "forehead", "eye_region", "nose"}) {
      INFO(name);
      REQUIRE(regions.count(name));
      CHECK(regions.at(name).indices.size() >= 5);
    }
    const auto& lips = regions.at("lips").indices;
    CHECK(std::binary_search(lips.begin(), lips.end(), t.lip_pair.upper));
    CHECK(std::binary_search(lips.begin(), lips.end(), t.lip_pair.lower));
  }
  CHECK_THROWS_AS(make_head_topology(10), InputError);
}

TEST_CASE("visemes of espeak-ng phonemes", "[synth]") {
  CHECK(viseme_of("p").closure == 1.0);
  CHECK(viseme_of("m").closure == 1.0);
  CHECK(viseme_of("f").labiodental == 1.0);
  CHECK(viseme_of("u:").rounding > 0.5);
  CHECK(viseme_of("w").rounding > 0.5);
  CHECK(viseme_of("a").jaw > viseme_of("E").jaw);
  CHECK(viseme_of("E").jaw > viseme_of("i:").jaw);
  CHECK(viseme_of("_:").pause);
  CHECK(viseme_of("@2").jaw == viseme_of("@").jaw);  // stress digits stripped
  CHECK(viseme_of("aI3").jaw == viseme_of("aI").jaw);
  CHECK(viseme_of("t").closure == 0.0);
}

TEST_CASE("coarticulation: rest in silence, closure at bilabials, smooth in between", "[synth]") {
  // silence 0–0.3, m 0.3–0.38, a 0.38–0.6, p 0.6–0.66, i: 0.66–0.85, silence to 1.2 s
  const std::vector<PhonemeEvent> ph = {{"m", 0.30, 0.38}, {"a", 0.38, 0.60}, {"p", 0.60, 0.66}, {"i:", 0.66, 0.85}, {"_:", 0.85, 0.86}};
  SpeakingStyle st;
  st.anticipation = 0;
  const std::vector<int16_t> audio(static_cast<size_t>(1.2 * 22050), 0);
  const MotionTrack m = coarticulate(ph, 1.2, 72, 60.0, st, audio, 22050);
  REQUIRE(m.frames == 72);
  REQUIRE(m.jaw.size() == 72);
  CHECK(m.jaw[0] < 0.002);
  CHECK(m.activity[0] < 0.02);
  CHECK(m.jaw[71] < 0.002);
  const auto at = [](const std::vector<double>& v, double t) { return v[static_cast<size_t>(std::lround(t * 60))]; };
  CHECK(at(m.closure, 0.34) > 0.9);
  CHECK(at(m.closure, 0.63) > 0.9);
  CHECK(at(m.closure, 0.49) < 0.2);
  CHECK(at(m.jaw, 0.49) > 0.09);                 // open vowel: the jaw opens most
  CHECK(at(m.jaw, 0.49) > 1.5 * at(m.jaw, 0.75));  // more than for i:
  CHECK(at(m.spread, 0.75) > 0.5);
  double max_step = 0;
  for (size_t f = 1; f < 72; ++f) max_step = std::max(max_step, std::abs(m.jaw[f] - m.jaw[f - 1]));
  CHECK(max_step < 0.3 * at(m.jaw, 0.49));  // not a step function
  // Anticipation moves the articulation earlier.
  st.anticipation = 0.04;
  const MotionTrack early = coarticulate(ph, 1.2, 72, 60.0, st, audio, 22050);
  CHECK(at(early.jaw, 0.36) > at(m.jaw, 0.36));
}

TEST_CASE("face animator: rest pose, jaw opening, mirror symmetry of the asymmetry style", "[synth]") {
  const HeadTopology t = make_head_topology(1000);
  const auto tmpl = head_template(t, HeadShape{});
  const size_t V = static_cast<size_t>(t.vertices);
  MotionTrack tr;
  tr.frames = 2;
  tr.jaw = {0.0, 0.12};
  tr.closure = {0.0, 0.0};
  tr.labiodental = {0.0, 0.0};
  tr.rounding = {0.0, 0.3};
  tr.spread = {0.0, 0.2};
  tr.activity = {0.0, 1.0};
  tr.brow = {0.0, 0.5};
  SpeakingStyle st;
  st.idio_amp = 0;
  st.jaw_shift = 0;
  st.asymmetry = 0.8;
  std::vector<float> a(V * 3), b(V * 3);
  FaceAnimator plus(t, tmpl, st);
  plus.frame(tr, 0, a.data());
  for (size_t i = 0; i < V * 3; ++i) REQUIRE(a[i] == static_cast<float>(tmpl[i]));  // rest = template
  plus.frame(tr, 1, a.data());
  const size_t u = static_cast<size_t>(t.lip_pair.upper) * 3, l = static_cast<size_t>(t.lip_pair.lower) * 3;
  const double rest_gap = tmpl[u + 1] - tmpl[l + 1];
  const double gap = std::hypot(a[u] - a[l], a[u + 1] - a[l + 1], a[u + 2] - a[l + 2]);
  CHECK(gap > rest_gap + 0.008);  // ~0.1 m from the hinge × 0.12 rad
  CHECK(a[l + 1] < tmpl[l + 1] - 0.008);
  CHECK(std::abs(a[u + 1] - tmpl[u + 1]) < 0.002);  // the upper lip does not follow the jaw

  st.asymmetry = -0.8;
  FaceAnimator minus(t, tmpl, st);
  minus.frame(tr, 1, b.data());
  // The mean head is mirror-symmetric (x → −x): the +0.8 animation mirrored equals the −0.8 one.
  std::map<std::tuple<long, long, long>, size_t> where;
  auto key = [](double x, double y, double z) {
    return std::make_tuple(std::lround(x * 1e7), std::lround(y * 1e7), std::lround(z * 1e7));
  };
  for (size_t v = 0; v < V; ++v) where[key(tmpl[v * 3], tmpl[v * 3 + 1], tmpl[v * 3 + 2])] = v;
  size_t mirrored = 0;
  double worst = 0, left = 0, right = 0;
  for (size_t v = 0; v < V; ++v) {
    auto it = where.find(key(-tmpl[v * 3], tmpl[v * 3 + 1], tmpl[v * 3 + 2]));
    if (it == where.end()) continue;
    const size_t w = it->second;
    ++mirrored;
    worst = std::max({worst, static_cast<double>(std::abs(a[v * 3] + b[w * 3])), static_cast<double>(std::abs(a[v * 3 + 1] - b[w * 3 + 1])),
                      static_cast<double>(std::abs(a[v * 3 + 2] - b[w * 3 + 2]))});
    const double d = std::hypot(a[v * 3] - tmpl[v * 3], a[v * 3 + 1] - tmpl[v * 3 + 1], a[v * 3 + 2] - tmpl[v * 3 + 2]);
    if (tmpl[v * 3] > 0.004) left += d;
    if (tmpl[v * 3] < -0.004) right += d;
  }
  CHECK(mirrored > V * 9 / 10);
  CHECK(worst < 2e-6);
  CHECK(left > 1.05 * right);  // +asymmetry moves the +x side more
}

TEST_CASE("speech: espeak-ng phoneme events are the timing ground truth", "[synth]") {
  VoiceSettings v;
  v.voice = "en";
  v.rate = 175;
  const Utterance u = synthesize_speech("Peter bought a map of the moon.", v);
  CHECK(u.sample_rate == 22050);
  CHECK(u.voice == "en");
  const double dur = static_cast<double>(u.samples.size()) / u.sample_rate;
  CHECK(dur > 1.0);
  CHECK(dur < 2.5);
  // espeak-ng's phoneme events for this sentence, recorded from Debian bookworm's libespeak-ng
  // when the synthesizer was written: p@48 i:@81 t@216 … m@1113 u:@1215 n@1371 (ms)
  std::map<std::string, std::vector<double>> at;
  for (const auto& p : u.phonemes) at[p.phoneme].push_back(p.start);
  REQUIRE(at.count("p"));
  REQUIRE(at.count("u:"));
  REQUIRE(at.count("n"));
  CHECK(at["p"].front() == Approx(0.048).margin(0.0015));
  CHECK(at["i:"].front() == Approx(0.081).margin(0.0015));
  CHECK(at["u:"].back() == Approx(1.215).margin(0.0015));
  CHECK(at["n"].back() == Approx(1.371).margin(0.0015));
  CHECK(std::find(at["m"].begin(), at["m"].end(), 1.113) != at["m"].end());
  for (size_t i = 1; i < u.phonemes.size(); ++i) CHECK(u.phonemes[i].start >= u.phonemes[i - 1].start);

  v.voice = "no-such-voice+m3";
  const Utterance f = synthesize_speech("Help the woman.", v);
  CHECK(f.voice == "en");  // deterministic fallback
  CHECK(voice_fallbacks("en-gb-scotland+m3") == std::vector<std::string>{"en-gb-scotland+m3", "en-gb-scotland", "en"});
}

TEST_CASE("Rng: xoshiro256** seeded by splitmix64 matches a Python reference", "[synth]") {
  // Reference: Vigna's algorithms written out in Python (independent of this C++ code).
  const char* py = R"PY(
M = (1 << 64) - 1
def splitmix(x):
    x = (x + 0x9E3779B97F4A7C15) & M
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
    return x, z ^ (z >> 31)
def rotl(x, k): return ((x << k) | (x >> (64 - k))) & M
x = 12345
s = []
for _ in range(4):
    x, z = splitmix(x)
    s.append(z)
out = []
for _ in range(3):
    r = (rotl((s[1] * 5) & M, 7) * 9) & M
    t = (s[1] << 17) & M
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = rotl(s[3], 45)
    out.append(r)
print(' '.join(str(v) for v in out))
)PY";
  test::ScratchDir tmp("synth-rng");
  {
    std::ofstream(tmp / "rng.py") << py;
  }
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + (tmp / "rng.py"));
  REQUIRE(r.exit_code == 0);
  Rng rng(12345);
  std::ostringstream ours;
  ours << rng.next() << ' ' << rng.next() << ' ' << rng.next() << '\n';
  CHECK(ours.str() == r.out);
  Rng u(7);
  for (int i = 0; i < 1000; ++i) {
    const double x = u.uniform();
    REQUIRE(x >= 0.0);
    REQUIRE(x < 1.0);
  }
  Rng a = Rng::derive(1, "style"), b = Rng::derive(1, "shape");
  CHECK(a.next() != b.next());
}

}  // namespace LIPBENCH_UNITY_ID
