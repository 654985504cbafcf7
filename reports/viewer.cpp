// The viewer's data packing (viewer.hpp): 16-bit offsets from the reference, time differences in
// two byte planes, deflated with zlib; the wav bytes; the page budget; reading three.js.
#include "reports/viewer.hpp"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "reports/escape.hpp"

namespace lipbench::reports {
namespace {

std::string deflate_bytes(const std::string& raw, const std::string& what) {
  uLongf n = compressBound(static_cast<uLong>(raw.size()));
  std::string out(n, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(out.data()), &n, reinterpret_cast<const Bytef*>(raw.data()),
                           static_cast<uLong>(raw.size()), Z_BEST_COMPRESSION);
  if (rc != Z_OK) throw InputError(InputName(what), "deflate failed (zlib code " + std::to_string(rc) + ")");
  out.resize(n);
  return out;
}

void put_f32(std::string& s, float v) {
  unsigned char b[4];
  std::memcpy(b, &v, 4);  // little-endian hosts only (as the page's Float32Array)
  s.append(reinterpret_cast<const char*>(b), 4);
}

void put_u32(std::string& s, uint32_t v) {
  for (int k = 0; k < 4; ++k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
}

std::string read_text(const std::string& path, std::string* why) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *why = path + " is missing";
    return {};
  }
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (s.empty()) *why = path + " is empty";
  return s;
}

}  // namespace

double quantisation_step(double max_abs_offset) {
  return std::max(max_abs_offset / 32767.0, kViewerMinStep);
}

int16_t quantise(double offset, double step) {
  const double q = std::round(offset / step);
  return static_cast<int16_t>(std::clamp(q, -32767.0, 32767.0));
}

size_t viewer_raw_bytes(int64_t frames, int64_t vertices, size_t tracks) {
  const auto T = static_cast<size_t>(frames), V = static_cast<size_t>(vertices);
  return 12 * V + tracks * 6 * T * V;
}

size_t base64_chars(size_t bytes) { return 4 * ((bytes + 2) / 3); }

size_t PackedViewerSequence::page_bytes() const {
  return base64_chars(blob.size()) + (wav.empty() ? 0 : base64_chars(wav.size())) + meta_json.size();
}

PackedViewerSequence pack_viewer_sequence(const ViewerSequence& s) {
  const InputName name("viewer sequence " + s.id);
  const auto T = static_cast<size_t>(s.frames), V = static_cast<size_t>(s.vertices);
  if (s.frames < 1 || s.vertices < 1) throw InputError(name, "no frames or no vertices");
  if (s.reference.size() != 3 * V) throw InputError(name, "reference has " + std::to_string(s.reference.size() / 3) + " vertices, not " + std::to_string(V));
  if (s.tracks.empty() || s.names.size() != s.tracks.size())
    throw InputError(name, std::to_string(s.names.size()) + " names for " + std::to_string(s.tracks.size()) + " tracks");
  if (!s.lip_methods.empty() && s.lip_methods.size() + 1 != s.tracks.size())
    throw InputError(name, std::to_string(s.lip_methods.size()) + " method curves for " + std::to_string(s.tracks.size() - 1) + " methods");
  const size_t n = T * V * 3;
  double top = 0;
  for (const auto& tr : s.tracks) {
    if (tr.size() != n) throw InputError(name, "a track has " + std::to_string(tr.size()) + " values, not T·V·3 = " + std::to_string(n));
    for (size_t i = 0; i < n; ++i) {
      const double o = static_cast<double>(tr[i]) - static_cast<double>(s.reference[i % (3 * V)]);
      if (!std::isfinite(o)) throw InputError(name, "non-finite vertex in frame " + std::to_string(i / (3 * V)));
      top = std::max(top, std::abs(o));
    }
  }
  PackedViewerSequence p;
  p.step = quantisation_step(top);
  std::string raw;
  raw.reserve(viewer_raw_bytes(s.frames, s.vertices, s.tracks.size()));
  for (float v : s.reference) put_f32(raw, v);
  std::string lo(n, '\0'), hi(n, '\0');
  std::vector<int16_t> prev(3 * V, 0);
  for (const auto& tr : s.tracks) {
    std::fill(prev.begin(), prev.end(), int16_t{0});
    for (size_t i = 0; i < n; ++i) {
      const size_t j = i % (3 * V);
      const int16_t q = quantise(static_cast<double>(tr[i]) - static_cast<double>(s.reference[j]), p.step);
      const auto d = static_cast<uint16_t>(static_cast<uint16_t>(q) - static_cast<uint16_t>(prev[j]));  // mod 2^16
      prev[j] = q;
      lo[i] = static_cast<char>(d & 0xffu);
      hi[i] = static_cast<char>(d >> 8);
    }
    raw += lo;
    raw += hi;
  }
  p.raw_bytes = raw.size();
  p.blob = deflate_bytes(raw, "viewer sequence " + s.id);
  p.wav = s.wav;
  nlohmann::json m;
  m["id"] = s.id;
  m["subject"] = s.subject;
  m["fps"] = s.fps;
  m["frames"] = s.frames;
  m["vertices"] = s.vertices;
  m["step"] = p.step;
  m["names"] = s.names;
  auto rounded = [](const std::vector<double>& c) {  // 0.001 mm: plenty for a plot, a third of the text
    std::vector<double> o;
    o.reserve(c.size());
    for (double v : c) o.push_back(std::round(v * 1000.0) / 1000.0);
    return o;
  };
  m["lip_gt"] = rounded(s.lip_gt);
  nlohmann::json lm = nlohmann::json::array();
  for (const auto& c : s.lip_methods) lm.push_back(rounded(c));
  m["lip_methods"] = lm;
  m["curve_note"] = s.curve_note;
  m["audio"] = !s.wav.empty();
  m["audio_note"] = s.audio_note;
  m["blob_bytes"] = p.blob.size();
  m["raw_bytes"] = p.raw_bytes;
  p.meta_json = m.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return p;
}

std::string pack_viewer_faces(const std::vector<std::array<int32_t, 3>>& faces) {
  std::string raw;
  raw.reserve(faces.size() * 12);
  for (const auto& f : faces)
    for (int32_t i : f) put_u32(raw, static_cast<uint32_t>(i));
  return deflate_bytes(raw, "viewer faces");
}

std::string wav_bytes(const std::vector<float>& samples, int sample_rate) {
  std::string s;
  auto u32 = [&](uint32_t v) { put_u32(s, v); };
  auto u16 = [&](uint16_t v) {
    s.push_back(static_cast<char>(v & 0xffu));
    s.push_back(static_cast<char>(v >> 8));
  };
  const auto data = static_cast<uint32_t>(samples.size() * 2);
  s += "RIFF";
  u32(36 + data);
  s += "WAVEfmt ";
  u32(16);
  u16(1);  // PCM
  u16(1);  // mono
  u32(static_cast<uint32_t>(sample_rate));
  u32(static_cast<uint32_t>(sample_rate) * 2);
  u16(2);
  u16(16);
  s += "data";
  u32(data);
  for (float x : samples) {
    const double v = std::clamp(std::round(static_cast<double>(x) * 32768.0), -32768.0, 32767.0);
    u16(static_cast<uint16_t>(static_cast<int16_t>(v)));
  }
  return s;
}

ViewerBudget fit_viewer_budget(const std::vector<size_t>& sequence_bytes, size_t faces_bytes, size_t limit) {
  ViewerBudget b;
  for (size_t i = 0; i < sequence_bytes.size(); ++i) {
    const size_t with = b.bytes + sequence_bytes[i] + (b.kept.empty() ? faces_bytes : 0);
    if (with <= limit) {
      b.kept.push_back(i);
      b.bytes = with;
    } else {
      b.dropped.push_back(i);
    }
  }
  return b;
}

std::optional<ViewerLibrary> load_viewer_library(const std::string& dir, std::string* why) {
  namespace fs = std::filesystem;
  ViewerLibrary lib;
  lib.dir = dir;
  lib.three_js = read_text((fs::path(dir) / "three.min.js").string(), why);
  if (lib.three_js.empty()) return std::nullopt;
  lib.orbit_controls_js = read_text((fs::path(dir) / "examples" / "js" / "controls" / "OrbitControls.js").string(), why);
  if (lib.orbit_controls_js.empty()) return std::nullopt;
  const size_t r = lib.three_js.find("REVISION=\"");
  if (r != std::string::npos) {
    const size_t b = r + 10, e = lib.three_js.find('"', b);
    if (e != std::string::npos && e - b < 16) lib.revision = lib.three_js.substr(b, e - b);
  }
  // Inline <script> text ends at the first "</script": never in these files, escaped if it were.
  for (std::string* js : {&lib.three_js, &lib.orbit_controls_js})
    for (size_t p = 0; (p = js->find("</script", p)) != std::string::npos;) js->replace(p, 2, "<\\/"), p += 3;
  return lib;
}

}  // namespace lipbench::reports
