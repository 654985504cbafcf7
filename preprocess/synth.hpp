#pragma once
/// \file synth.hpp
/// The embedded default dataset: `lipbench synth` writes a synthetic talking-head dataset in the
/// raw VOCASET layout (FORMATS.md), because VOCASET itself is licensed and cannot be shipped.
/// Real speech from espeak-ng, its phoneme events as the timing ground truth, a procedural head
/// mesh animated at 60 fps by a Cohen–Massaro coarticulation model, and one speaking style per
/// subject. docs/SYNTH.md describes the model, the layout and the presets.
///
///   SynthOptions opt;
///   opt.preset = "mini";            // "tiny" (tests), "mini" (demo), "full" (VOCASET's scale)
///   opt.out = "data/synth";
///   opt.seed = 1;
///   SynthSummary s = generate_synth(opt);   // data/synth/data_verts.npy, ... (atomic folder)
///
/// \note Determinism: the same seed gives byte-identical files for any thread count. Every random
/// draw comes from `Rng` (xoshiro256** seeded by splitmix64), never from <random>'s distributions,
/// whose output is implementation-defined; files hold no time stamps.
/// \note Units: meters, seconds; vertices at 60 fps; audio int16 at 22050 Hz.
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/rng.hpp"

namespace lipbench::preprocess {

// ---------------------------------------------------------------------------------------------
// The generator
// ---------------------------------------------------------------------------------------------

/// One group of subjects in a preset: which split they belong to and which sentences they say.
struct SynthGroup {
  std::string split;           ///< "train", "val" or "test"
  int subjects = 0;
  std::vector<int> sentences;  ///< sentence numbers (1-based: sentence01 ...)
};

/// Sizes of a generated dataset and the rules of its splits.json.
struct SynthPreset {
  std::string name;
  int64_t vertices = 0;  ///< V of the head mesh
  std::vector<SynthGroup> groups;
  /// splits.json: split name → [first, last] sentence number; "adapt" (the adaptation sentences)
  /// and "adapt_val" (their validation sentences, optional) cover the test subjects.
  std::map<std::string, std::array<int, 2>> split_sentences;
  /// > 0: the articulation amplitude of the test subjects, in place of their drawn one (drawn
  /// amplitudes lie in [0.75, 1.30]). The "mini" preset's test subject articulates more than any
  /// training subject can, so that a generalized model under-articulates for it and adaptation
  /// has a personal style to recover (docs/SYNTH.md).
  double test_amplitude = 0;
};

/// "tiny" (2 train × 2 sentences, 1 val × 1, 1 test × 3; V = 400; for tests), "mini" (4 × 10,
/// 1 × 5, 1 × 28; V = 1000; the demo), "full" (8 × 40, 2 × 40, 2 × 40; V = 5023; VOCASET's scale).
/// \throw OptionError("preset", ...) for another name.
SynthPreset synth_preset(const std::string& name);

/// The name of the n-th synthetic subject (1-based, over the preset's groups in order):
/// "SynthTalk_000001_TA", ...
std::string synth_subject_name(int n);

/// The preset's training subjects in the order its splits.json lists them (the one-hot order of
/// a model trained on it, tools/train_tiny_imitator.py): the subjects of its "train" groups.
std::vector<std::string> synth_train_subjects(const SynthPreset& p);

struct SynthOptions {
  std::string preset = "mini";
  std::string out;         ///< output folder; must not exist or be empty unless `force`
  uint64_t seed = 1;
  int threads = 0;         ///< face animation threads; 0 = all cores. Output does not depend on it.
  bool force = false;      ///< replace an existing non-empty `out`
  bool progress = true;    ///< progress bars on stderr (only when stderr is a terminal)
};

struct SynthSummary {
  std::string out;
  int subjects = 0;
  int sequences = 0;
  int64_t frames = 0;    ///< rows of data_verts.npy
  int64_t vertices = 0;  ///< V
  double fps = 60;       ///< the frame rate of the vertex data (VOCASET's 60; biwi-mini 25)
  double audio_seconds = 0;
  uint64_t bytes = 0;    ///< total size of the files written
};

/// Generates the dataset into `opt.out`: written into `<out>.tmp-<pid>` and renamed at the end,
/// so a failed or interrupted run (check_interrupted) leaves no `out`.
/// Files: data_verts.npy (N, V, 3) float32, subj_seq_to_idx.pkl, raw_audio_fixed.pkl,
/// templates.pkl (V, 3) float64, masks.pkl, regions.json, template.ply, splits.json,
/// phonemes.json, synth.json.
/// \throw InputError (bad preset, `out` exists and is not empty), IOError (writing failed),
/// Interrupted.
SynthSummary generate_synth(const SynthOptions& opt);

/// `--preset biwi-mini` (generate_synth calls it): BIWI's processed layout as CodeTalker and
/// FaceFormer read it (docs/FORMATS.md "BIWI"): vertices_npy/<subj>_eNN.npy (T, 23370·3) float32
/// at 25 fps, wav/<subj>_eNN.wav (int16, espeak-ng's 22050 Hz), templates.pkl {subj: (23370, 3)
/// float64}, regions/lve.txt and fdd.txt (indices joined by ", "), BIWI.ply (faces), synth.json.
/// Subjects F2 and M3 (e01, e02 train; e33 val; e37 test-a) and F1 (e37, test-b); one short word
/// each (46 MB in all). Same atomicity and determinism as generate_synth.
SynthSummary generate_synth_biwi(const SynthOptions& opt);

// ---------------------------------------------------------------------------------------------
// Building blocks (used by the generator; exposed for tests and for users who want the pieces)
// ---------------------------------------------------------------------------------------------

/// Deterministic PRNG: lipbench's xoshiro256** seeded through splitmix64 (core/rng.hpp).
using Rng = lipbench::Rng;

/// The sentence texts: Harvard sentences lists 1–8 (IEEE 1969, public domain), 80 of them.
const std::vector<std::string>& harvard_sentences();

/// A phoneme of the espeak-ng timeline, in seconds from the start of the audio clip.
struct PhonemeEvent {
  std::string phoneme;  ///< espeak-ng mnemonic ("p", "i:", "aI", "_:" for a pause)
  double start = 0;
  double end = 0;
};

struct VoiceSettings {
  std::string voice = "en";  ///< espeak-ng voice, optionally "+variant" ("en-us+f2")
  int rate = 160;            ///< words per minute (80–450)
  int pitch = 50;            ///< 0–100
  int range = 50;            ///< 0–100
};

struct Utterance {
  std::vector<int16_t> samples;  ///< mono int16
  int sample_rate = 22050;
  std::vector<PhonemeEvent> phonemes;
  std::string voice;  ///< the voice actually used (after fallback)
};

/// The voice names tried for `wanted` ("en-gb-scotland+m3" → itself, "en-gb-scotland", "en").
std::vector<std::string> voice_fallbacks(const std::string& wanted);

/// Synthesizes `text` with espeak-ng (synchronous mode, 22050 Hz, phoneme events). espeak-ng has
/// global state: calls are serialised by a mutex; the generator makes them from one thread.
/// A voice that is missing falls back along voice_fallbacks(). \throw InputError when espeak-ng
/// cannot be initialised (data folder missing) or no voice of the list exists.
Utterance synthesize_speech(const std::string& text, const VoiceSettings& voice);

/// Per-subject template variation (multiplicative or additive, 0 = the mean head).
struct HeadShape {
  double scale_x = 0, scale_y = 0, scale_z = 0;  ///< relative radii changes (±0.04)
  double nose = 0;        ///< relative nose size (±0.2)
  double lips = 0;        ///< relative lip thickness (±0.25)
  double chin = 0;        ///< relative chin prominence (±0.3)
  double eyes = 0;        ///< relative eye-socket depth (±0.2)
  double mouth_width = 0; ///< relative (±0.08)
  double jaw_width = 0;   ///< relative (±0.06)
  double lip_gap = 0.0015;  ///< rest gap between the lip edges at the midline, meters
};

/// The procedural head: a latitude–longitude grid over a deformed ellipsoid (top pole closed, neck
/// open), denser around the mouth, with the mouth a slit along one grid row whose interior vertices
/// exist twice (upper and lower lip edge), so the mouth can open. Extra vertices (quad centres at
/// the back of the head) make V exactly the requested count.
struct HeadTopology {
  int64_t vertices = 0;
  std::vector<std::array<int32_t, 3>> faces;  ///< outward-oriented triangles
  /// Per-vertex surface parameters: polar angle from the top (rad), azimuth (0 = front, + toward
  /// +x), and lip side (+1 upper lip edge, -1 lower lip edge, 0 elsewhere).
  std::vector<double> theta, phi;
  std::vector<int8_t> side;
  double mouth_theta = 0;  ///< the slit row's polar angle
  double mouth_half = 0;   ///< the mouth corners' azimuth (rad)
  LipPair lip_pair;        ///< upper and lower lip edge at the midline
  int rows = 0, cols = 0;
};

/// \throw InputError when `vertices` is below 300 or above 200000.
HeadTopology make_head_topology(int64_t vertices);
/// V×3 positions (meters; y up, z toward the viewer, the head ~0.2 m tall from crown to chin).
std::vector<double> head_template(const HeadTopology& topo, const HeadShape& shape);
/// FLAME_masks-like regions: lips, face, forehead, eye_region, left_eye_region, right_eye_region,
/// nose, scalp, neck. Indices sorted and unique.
std::map<std::string, Region> head_regions(const HeadTopology& topo);
/// Writes `dir`/lve.txt (the lips) and `dir`/fdd.txt (the upper face: forehead ∪ eye region,
/// sorted, unique), indices joined by ", " as CodeTalker and ProbTalk3D ship their region files;
/// returns the upper face's indices.
std::vector<int32_t> write_index_regions(const std::filesystem::path& dir, const std::map<std::string, Region>& regions);

/// A subject's speaking style (drawn from the seed; docs/SYNTH.md lists the ranges).
struct SpeakingStyle {
  double amplitude = 1;     ///< scales jaw opening and lip motion
  double rounding = 1;      ///< scales rounding/protrusion
  double asymmetry = 0;     ///< −1..1: + moves the +x side of the mouth more
  double smile = 0;         ///< 0..1: corners up and out while speaking
  double anticipation = 0.02;  ///< seconds the articulation leads the sound
  double carryover = 1;     ///< width of the dominance after a phoneme relative to before it
  double brow = 0.5;        ///< 0..1: brow raise following the voice energy
  double jaw_shift = 0;     ///< lateral jaw shift per radian of opening, meters
  // The idiosyncratic deformation field: a Gaussian bump on one lip, driven by the jaw opening.
  double idio_s = 0;        ///< horizontal centre, in mouth half-widths (−1..1)
  int idio_lip = -1;        ///< −1 lower lip, +1 upper lip
  double idio_width = 0.3;  ///< in mouth half-widths
  std::array<double, 3> idio_dir{0, -1, 0};  ///< unit direction
  double idio_amp = 0.002;  ///< meters at full jaw opening
};

SpeakingStyle draw_style(Rng& rng);
HeadShape draw_head_shape(Rng& rng);

/// Articulation parameters per frame, after coarticulation.
struct MotionTrack {
  int64_t frames = 0;
  std::vector<double> jaw;          ///< jaw opening, radians (≥ 0)
  std::vector<double> closure;      ///< bilabial closure 0..1
  std::vector<double> labiodental;  ///< lower lip to upper teeth 0..1
  std::vector<double> rounding;     ///< rounding/protrusion 0..1
  std::vector<double> spread;       ///< lip spreading 0..1
  std::vector<double> activity;     ///< speaking (1) vs silence (0)
  std::vector<double> brow;         ///< voice-energy envelope 0..1
};

/// Viseme targets of one espeak-ng phoneme (en): jaw (rad), closure, labiodental, rounding,
/// spread, and whether it is a pause.
struct Viseme {
  double jaw = 0, closure = 0, labiodental = 0, rounding = 0, spread = 0;
  bool pause = false;
  bool vowel = false;
};
Viseme viseme_of(const std::string& phoneme);

/// Cohen–Massaro coarticulation: each phoneme contributes its viseme target weighted by a
/// dominance function exp(−(|τ|/w)^1.5) around its (anticipation-shifted) centre; the parameter
/// is the dominance-weighted mean. Bilabial closure and labiodental contact have strong, narrow
/// dominance (they are reached even between open vowels); silence pulls back to rest.
/// `audio` gives the brow envelope. Frame f is at time f / fps.
MotionTrack coarticulate(const std::vector<PhonemeEvent>& phonemes, double duration_s, int64_t frames,
                         double fps, const SpeakingStyle& style, const std::vector<int16_t>& audio,
                         int sample_rate);

/// Turns a MotionTrack into vertex positions: jaw rotation about a hinge axis (x axis behind the
/// mouth) weighted by a smooth jaw field, lip deformation fields with Gaussian falloff from the
/// mouth (closure, labiodental, rounding, spreading, smile), the brow field, the subject's
/// asymmetry and idiosyncratic field. Immutable after construction: frames may be computed from
/// any number of threads.
class FaceAnimator {
 public:
  FaceAnimator(const HeadTopology& topo, std::vector<double> tmpl, const SpeakingStyle& style);
  /// Writes frame `f` of `track` into `out` (V×3 float, meters).
  void frame(const MotionTrack& track, int64_t f, float* out) const;
  const std::vector<double>& template_positions() const noexcept { return tmpl_; }

 private:
  struct Active {
    int32_t v;
    double w_jaw;    // jaw rotation weight
    double w_lower;  // how much the closure / labiodental contact undoes the jaw (lower lip)
    double asym;     // asymmetry factor of the jaw-following lip motion
    std::array<double, 3> closure, labio, round, spread, smile, brow, idio;
  };
  std::vector<double> tmpl_;
  std::vector<float> tmpl_f_;
  std::vector<Active> active_;
  SpeakingStyle style_;
  std::array<double, 3> hinge_{};
};

}  // namespace lipbench::preprocess
