#pragma once
/// \file viewer.hpp
/// The interactive viewer of report.html (docs/REPORTS.md, "Viewer"): the ground truth and every
/// method's prediction of a few sequences, drawn side by side with three.js (WebGL), played in sync
/// with the sentence's audio, with the lip-distance plot under them. This file packs the data and
/// writes the page's block; what goes in (aligned frames, curves, audio) comes from
/// pipeline/report_viewer.hpp.
///
///   reports::ViewerSequence s;               // id, fps, reference (template), tracks (GT first), curves, wav
///   reports::PackedViewerSequence p = reports::pack_viewer_sequence(s);   // 16-bit offsets, deflated
///   std::optional<reports::ViewerLibrary> lib = reports::load_viewer_library("/usr/share/javascript/three");
///   std::string block = reports::viewer_html({p}, reports::pack_viewer_faces(faces), *lib, {});
///
/// Packing (per sequence): the vertices of each track are offsets from the reference mesh (the
/// subject's template), quantised to int16 with one step per sequence, quantisation_step(), recorded
/// in the page; along time each value is stored as the difference from the previous frame (mod 2^16),
/// low bytes and high bytes in two planes, and the whole sequence is deflated (zlib); the page
/// inflates it with the browser's DecompressionStream. The faces are stored once for all sequences.
/// A decoded vertex is reference + q · step (float32): within step / 2 of the input.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace lipbench::reports {

/// The finest quantisation step (metres): 0.01 mm, far below what can be seen, and coarse enough
/// that the frame-to-frame differences of a moving face compress well.
inline constexpr double kViewerMinStep = 1e-5;

/// The step of a sequence whose largest |offset from the reference| is `max_abs_offset` metres:
/// max(max_abs_offset / 32767, kViewerMinStep), so that every offset fits in [-32767, 32767].
double quantisation_step(double max_abs_offset);

/// round(offset / step) clamped to [-32767, 32767]; |offset − q · step| ≤ step / 2 for every offset
/// with |offset| ≤ 32767 · step.
int16_t quantise(double offset, double step);

struct ViewerSequence {
  std::string id, subject;
  double fps = 30;          ///< of the tracks and the curves
  int64_t frames = 0;       ///< T
  int64_t vertices = 0;     ///< V
  std::vector<float> reference;             ///< V×3, metres: the offsets' origin (the subject's template)
  std::vector<std::string> names;           ///< one per track: "ground truth", then the methods
  std::vector<std::vector<float>> tracks;   ///< each T×V×3, metres, frame-aligned; tracks[0] is the ground truth
  /// Lip distance (mm) per frame: the ground truth's and each method's (same order as names[1..]);
  /// empty when the mesh has no known lip pair (the page then says so).
  std::vector<double> lip_gt;
  std::vector<std::vector<double>> lip_methods;
  std::string curve_note;   ///< why there is no curve ("" when there is one)
  std::string wav;          ///< bytes of a wav file of the sentence ("" = none: the viewer plays silently)
  std::string audio_note;   ///< why there is no audio ("" when there is)
};

struct PackedViewerSequence {
  std::string meta_json;   ///< the sequence's description for the page (id, names, step, fps, curves, notes)
  std::string blob;        ///< deflated reference + tracks (layout above)
  std::string wav;         ///< as ViewerSequence::wav
  double step = 0;         ///< the quantisation step, metres
  size_t raw_bytes = 0;    ///< bytes before deflate: viewer_raw_bytes(T, V, tracks)
  /// What the sequence adds to the page: base64 of the blob and of the wav, and meta_json.
  size_t page_bytes() const;
};

/// Bytes of a packed sequence before deflate: 12 V (float32 reference) + 6 T V per track (int16).
size_t viewer_raw_bytes(int64_t frames, int64_t vertices, size_t tracks);

/// Characters of the base64 text of `bytes` bytes: 4 · ceil(bytes / 3).
size_t base64_chars(size_t bytes);

/// \throw InputError(InputName(id)) for sizes that disagree (tracks, names, curves) or a non-finite vertex
PackedViewerSequence pack_viewer_sequence(const ViewerSequence& s);

/// The faces, once for all sequences: uint32 F×3, deflated.
std::string pack_viewer_faces(const std::vector<std::array<int32_t, 3>>& faces);

/// 16-bit PCM mono wav bytes of `samples` in [-1, 1] (round(x · 32768) clipped, as io::write_wav_pcm16).
std::string wav_bytes(const std::vector<float>& samples, int sample_rate);

/// Which sequences fit the page's budget: in the order given, each is kept when the bytes kept so
/// far plus its own (plus the faces, counted once with the first kept) stay ≤ `limit`, else dropped.
struct ViewerBudget {
  std::vector<size_t> kept, dropped;  ///< indices into the sizes given
  size_t bytes = 0;                   ///< of the kept ones and the faces (0 when none is kept)
};
ViewerBudget fit_viewer_budget(const std::vector<size_t>& sequence_bytes, size_t faces_bytes, size_t limit);

/// three.js (three.min.js and OrbitControls.js of examples/js/controls) as Debian's libjs-three installs it.
struct ViewerLibrary {
  std::string three_js, orbit_controls_js;
  std::string revision;  ///< three.js's REVISION, e.g. "111"
  std::string dir;       ///< where it was read from
};
/// The library in `dir`; nullopt with `why` set when a file is missing or unreadable.
std::optional<ViewerLibrary> load_viewer_library(const std::string& dir, std::string* why);

/// The viewer's section of report.html ("<h2>Viewer</h2>" ...): the packed sequences, the faces,
/// the library and the script, or, with no sequence, the notes alone. `notes` are shown above it.
std::string viewer_html(const std::vector<PackedViewerSequence>& seqs, const std::string& faces_blob,
                        const ViewerLibrary& lib, const std::vector<std::string>& notes);

/// The section with notes only (no library, no data): why the page has no viewer.
std::string viewer_note_html(const std::vector<std::string>& notes);

}  // namespace lipbench::reports
