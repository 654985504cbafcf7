#include "io/h5store.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <utility>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/signals.hpp"
#include "core/version.hpp"
#include "io/h5file.hpp"

namespace lipbench::io {
namespace {

using h5::AttrInfo;
using h5::check_plausible;
using h5::dataset_info;
using h5::DsInfo;
using h5::shape_string;
using h5::Ctx;
using h5::Hid;
using h5::kMaxStringBytes;
using h5::LinkInfo;
using h5::Member;
using h5::Store;
using h5::hdf5_message;
using h5::join;
using h5::link_kind;
using h5::members;
using h5::open_attr;
using h5::open_hdf5;
using h5::read_attr_string;
using h5::silence_hdf5;

constexpr const char* kFormat = "lipbench-store";
constexpr int kFormatVersion = 1;
constexpr hsize_t kChunkBytes = 256 * 1024;      // target size of a vertices chunk
constexpr hsize_t kAudioChunk = 64 * 1024;       // samples per audio chunk
constexpr int64_t kMaxFaces = 100'000'000;
constexpr int64_t kMaxSplitEntries = 10'000'000;

/// A number read from an attribute, for messages: integral values in int64 range as integers,
/// anything else (2^64 - 1 read as double, NaN) as %g — a cast to an integer would be undefined.
std::string number_text(double x) {
  if (std::isfinite(x) && x == std::floor(x) && std::fabs(x) < 9.2e18)
    return std::to_string(static_cast<long long>(x));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}


// ------------------------------------------------------------------------------------------ write

Hid vlen_utf8(const Ctx& c) {
  Hid t = c.id(H5Tcopy(H5T_C_S1), H5Tclose, "", "cannot create string type");
  c.ok(H5Tset_size(t.get(), H5T_VARIABLE), "", "cannot create string type");
  c.ok(H5Tset_cset(t.get(), H5T_CSET_UTF8), "", "cannot create string type");
  return t;
}

Hid make_group(const Ctx& c, hid_t loc, const std::string& name, const std::string& obj) {
  return c.id(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, obj,
              "cannot create group");
}

void write_attr(const Ctx& c, hid_t loc, const char* name, hid_t file_type, hid_t mem_type,
                const std::vector<hsize_t>& dims, const void* value, const std::string& obj) {
  std::string what = std::string("cannot write attribute ") + name;
  Hid space = dims.empty() ? c.id(H5Screate(H5S_SCALAR), H5Sclose, obj, what.c_str())
                           : c.id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                                  H5Sclose, obj, what.c_str());
  Hid a = c.id(H5Acreate2(loc, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose, obj,
               what.c_str());
  c.ok(H5Awrite(a.get(), mem_type, value), obj, what.c_str());
}

void write_attr_string(const Ctx& c, hid_t loc, const char* name, const std::string& v, const std::string& obj) {
  Hid t = vlen_utf8(c);
  const char* p = v.c_str();
  write_attr(c, loc, name, t.get(), t.get(), {}, &p, obj);
}

void write_attr_double(const Ctx& c, hid_t loc, const char* name, double v, const std::string& obj) {
  write_attr(c, loc, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, &v, obj);
}

void write_attr_int(const Ctx& c, hid_t loc, const char* name, int32_t v, const std::string& obj) {
  write_attr(c, loc, name, H5T_STD_I32LE, H5T_NATIVE_INT32, {}, &v, obj);
}

struct DatasetSpec {
  hid_t file_type = -1;
  hid_t mem_type = -1;
  std::vector<hsize_t> dims;
  std::vector<hsize_t> chunk;  // empty: contiguous
  int level = 0;               // deflate level, 0: no filters
  hid_t mem_space = H5S_ALL;   // selection in memory (strided vertices)
};

void write_dataset(const Ctx& c, hid_t loc, const std::string& name, const std::string& obj,
                   const DatasetSpec& s, const void* data) {
  Hid space = c.id(H5Screate_simple(static_cast<int>(s.dims.size()), s.dims.data(), nullptr), H5Sclose, obj,
                   "cannot create dataspace");
  Hid dcpl = c.id(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, obj, "cannot create property list");
  hsize_t n = 1;
  for (hsize_t d : s.dims) n *= d;
  if (!s.chunk.empty() && n > 0) {
    c.ok(H5Pset_chunk(dcpl.get(), static_cast<int>(s.chunk.size()), s.chunk.data()), obj, "cannot set chunking");
    if (s.level > 0) {
      if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0) c.fail(obj, "this HDF5 library has no deflate filter");
      c.ok(H5Pset_shuffle(dcpl.get()), obj, "cannot set the shuffle filter");
      c.ok(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(s.level)), obj, "cannot set the deflate filter");
    }
  }
  Hid ds = c.id(H5Dcreate2(loc, name.c_str(), s.file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                H5Dclose, obj, "cannot create dataset");
  if (n > 0) c.ok(H5Dwrite(ds.get(), s.mem_type, s.mem_space, H5S_ALL, H5P_DEFAULT, data), obj, "cannot write");
  if (ds.close() < 0) c.fail(obj, "cannot write");
}

void write_strings(const Ctx& c, hid_t loc, const std::string& name, const std::string& obj,
                   const std::vector<std::string>& values) {
  Hid t = vlen_utf8(c);
  std::vector<const char*> ptrs;
  ptrs.reserve(values.size());
  for (const auto& v : values) ptrs.push_back(v.c_str());
  DatasetSpec s;
  s.file_type = t.get();
  s.mem_type = t.get();
  s.dims = {static_cast<hsize_t>(values.size())};
  write_dataset(c, loc, name, obj, s, ptrs.data());
}

bool valid_name(const std::string& n) { return !n.empty() && n != "." && n.find('/') == std::string::npos; }

/// Everything a reader would reject is rejected before a file is created.
void check_writable(const std::string& path, const Dataset& d, const StoreWriteOptions& opt) {
  if (opt.compression < 0 || opt.compression > 9)
    throw InputError(path, "compression level " + std::to_string(opt.compression) + " is not in 0–9");
  std::set<std::pair<std::string, std::string>> seen;
  for (const auto& [key, s] : d.sequences) {
    const std::string what = "sequence '" + key + "'";
    if (!valid_name(s.subject) || !valid_name(s.sentence))
      throw InputError(path, what + " needs a subject and a sentence name without '/' to be stored");
    if (!seen.insert({s.subject, s.sentence}).second)
      throw InputError(path, what + ": another sequence has subject '" + s.subject + "' and sentence '" +
                                 s.sentence + "'");
    const VertexArray& v = s.vertices;
    if (v.frames < 0 || v.frames > kStoreMaxFrames || v.vertices < 1 || v.vertices > kStoreMaxVertices ||
        (v.frames > 0 && (v.data == nullptr || v.frame_stride < 3 * v.vertices)))
      throw InputError(path, what + " has invalid vertex array (" + std::to_string(v.frames) + " frames, " +
                                 std::to_string(v.vertices) + " vertices)");
    if (!std::isfinite(s.fps) || s.fps <= 0) throw InputError(path, what + " has no valid fps");
    if (!s.audio.empty() && (s.sample_rate <= 0 || static_cast<int64_t>(s.audio.size()) > kStoreMaxAudioSamples))
      throw InputError(path, what + " has audio without a valid sample rate");
    auto t = d.templates.find(s.subject);
    if (t != d.templates.end() && t->second.vertices != v.vertices)
      throw InputError(path, what + " has " + std::to_string(v.vertices) + " vertices but the template of '" +
                                 s.subject + "' has " + std::to_string(t->second.vertices));
  }
  for (const auto& [subject, t] : d.templates) {
    if (!valid_name(subject)) throw InputError(path, "template subject '" + subject + "' cannot be stored");
    if (t.vertices < 1 || t.vertices > kStoreMaxVertices ||
        static_cast<int64_t>(t.positions.size()) != 3 * t.vertices)
      throw InputError(path, "template '" + subject + "' has " + std::to_string(t.positions.size()) +
                                 " floats, expected 3 × " + std::to_string(t.vertices));
  }
  for (const auto& [name, r] : d.regions)
    if (!valid_name(name)) throw InputError(path, "region name '" + name + "' cannot be stored");
  for (const auto& [name, ids] : d.splits)
    if (!valid_name(name)) throw InputError(path, "split name '" + name + "' cannot be stored");
}

/// True when the template's positions_f64 holds values float32 cannot represent exactly.
bool has_f64_digits(const Template& t) {
  if (t.positions_f64.size() != t.positions.size()) return false;
  for (size_t i = 0; i < t.positions.size(); ++i)
    if (static_cast<double>(t.positions[i]) != t.positions_f64[i]) return true;
  return false;
}

void write_sequence(const Ctx& c, hid_t subject_group, const Sequence& s, const std::string& subj_obj,
                    int level) {
  const std::string obj = join(subj_obj, s.sentence);
  Hid g = make_group(c, subject_group, s.sentence, obj);
  write_attr_double(c, g.get(), "fps", s.fps, obj);

  const VertexArray& v = s.vertices;
  const auto T = static_cast<hsize_t>(v.frames), V = static_cast<hsize_t>(v.vertices);
  DatasetSpec spec;
  spec.file_type = H5T_IEEE_F32LE;
  spec.mem_type = H5T_NATIVE_FLOAT;
  spec.dims = {T, V, 3};
  const hsize_t frame_bytes = V * 3 * sizeof(float);
  spec.chunk = {std::clamp<hsize_t>(kChunkBytes / frame_bytes, 1, std::max<hsize_t>(T, 1)), V, 3};
  spec.level = level;
  Hid mem_space;
  if (T > 0 && v.frame_stride != v.vertices * 3) {
    // Strided view (e.g. every other frame of a 60 fps map): select the frames in place, no copy.
    const hsize_t mdims[2] = {T, static_cast<hsize_t>(v.frame_stride)};
    mem_space = c.id(H5Screate_simple(2, mdims, nullptr), H5Sclose, obj, "cannot create dataspace");
    const hsize_t start[2] = {0, 0}, count[2] = {T, V * 3};
    c.ok(H5Sselect_hyperslab(mem_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), obj,
         "cannot select frames");
    spec.mem_space = mem_space.get();
  }
  write_dataset(c, g.get(), "vertices", join(obj, "vertices"), spec, v.data);

  if (!s.audio.empty()) {
    DatasetSpec a;
    a.file_type = H5T_IEEE_F32LE;
    a.mem_type = H5T_NATIVE_FLOAT;
    a.dims = {static_cast<hsize_t>(s.audio.size())};
    a.chunk = {std::min<hsize_t>(a.dims[0], kAudioChunk)};
    a.level = level;
    write_dataset(c, g.get(), "audio", join(obj, "audio"), a, s.audio.data());
    write_attr_int(c, g.get(), "sample_rate", s.sample_rate, obj);
  }
}

// ------------------------------------------------------------------------------------------- read

/// Opens a member that must be a plain group or dataset (`want` = H5I_GROUP / H5I_DATASET).
Hid open_member(const Ctx& c, hid_t loc, const Member& m, H5I_type_t want, const std::string& obj) {
  if (m.type != H5L_TYPE_HARD) c.bad(obj, std::string("is a ") + link_kind(m.type) + ", not a stored object");
  Hid o = c.id(H5Oopen(loc, m.name.c_str(), H5P_DEFAULT), H5Oclose, obj, "cannot open");
  if (H5Iget_type(o.get()) != want) c.bad(obj, want == H5I_GROUP ? "is not a group" : "is not a dataset");
  return o;
}

/// Opens an optional child group / dataset by name: invalid Hid when absent.
Hid open_optional(const Ctx& c, hid_t loc, const std::string& name, H5I_type_t want, const std::string& obj) {
  htri_t e = H5Lexists(loc, name.c_str(), H5P_DEFAULT);
  if (e < 0) c.fail(obj, "cannot look up");
  if (e == 0) return Hid();
  LinkInfo li{};
  c.ok(H5Lget_info(loc, name.c_str(), &li, H5P_DEFAULT), obj, "cannot read link");
  return open_member(c, loc, Member{name, li.type}, want, obj);
}

bool has_attr(const Ctx& c, hid_t loc, const char* name, const std::string& obj) {
  htri_t e = H5Aexists(loc, name);
  if (e < 0) c.fail(obj, std::string("cannot look up attribute ") + name);
  return e > 0;
}

std::string require_attr_string(const Ctx& c, hid_t loc, const char* name, const std::string& obj) {
  std::string s;
  if (!read_attr_string(c, loc, name, obj, s)) c.bad(obj, std::string("attribute ") + name + " is not a string");
  return s;
}

/// Numeric attribute with exactly `count` elements, converted to double.
std::vector<double> read_attr_numbers(const Ctx& c, hid_t loc, const char* name, const std::string& obj,
                                      hssize_t count, bool integer) {
  AttrInfo a = open_attr(c, loc, name, obj);
  bool numeric = a.cls == H5T_INTEGER || (!integer && a.cls == H5T_FLOAT);
  if (!numeric || a.npoints != count)
    c.bad(obj, "attribute " + std::string(name) + " must be " +
                   (count == 1 ? (integer ? "an" : "a") : std::to_string(count)) + (integer ? " integer" : " number") +
                   (count == 1 ? "" : "s"));
  std::vector<double> v(static_cast<size_t>(count));
  c.ok(H5Aread(a.attr.get(), H5T_NATIVE_DOUBLE, v.data()), obj, (std::string("cannot read attribute ") + name).c_str());
  return v;
}



void read_all(const Ctx& c, const DsInfo& d, hid_t mem_type, void* buf, const std::string& obj) {
  if (d.elements() == 0) return;
  c.ok(H5Dread(d.ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf), obj, "cannot read data");
}

/// The whole dataset as float (callers bound the dims first).
std::vector<float> read_floats(const Ctx& c, const DsInfo& d, const std::string& obj) {
  uint64_t n = d.elements();
  check_plausible(c, d, n * sizeof(float), obj);
  std::vector<float> buf(static_cast<size_t>(n));
  read_all(c, d, H5T_NATIVE_FLOAT, buf.data(), obj);
  return buf;
}

std::vector<int64_t> read_ints(const Ctx& c, const DsInfo& d, const std::string& obj) {
  uint64_t n = d.elements();
  check_plausible(c, d, n * H5Tget_size(d.type.get()), obj);
  std::vector<int64_t> buf(static_cast<size_t>(n));
  read_all(c, d, H5T_NATIVE_INT64, buf.data(), obj);
  return buf;
}

std::string dims_limit_message(const std::string& what, hsize_t v, int64_t limit) {
  return what + " " + std::to_string(v) + " exceeds the limit of " + std::to_string(limit);
}

/// First non-finite value → FormatError naming the frame (`per_frame` floats per frame).
void check_finite(const Ctx& c, const std::vector<float>& v, uint64_t per_frame, const std::string& obj,
                  const char* unit) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      std::string kind = std::isnan(v[i]) ? "NaN" : "Inf";
      if (per_frame > 1)
        c.bad(obj, kind + " at frame " + std::to_string(i / per_frame) + " (vertex " +
                       std::to_string((i % per_frame) / 3) + ")");
      if (std::string(unit) == "coordinate")
        c.bad(obj, kind + " at vertex " + std::to_string(i / 3) + " (coordinate " + std::to_string(i % 3) + ")");
      c.bad(obj, kind + " at " + unit + " " + std::to_string(i));
    }
  }
}

Store open_store(const std::string& path) {
  Store s = open_hdf5(path);
  const Ctx& c = s.ctx;
  hid_t root = s.file.get();
  if (!has_attr(c, root, "format", "/"))
    throw InputError(path, "HDF5 file but not a lipbench store (no root attribute 'format')");
  std::string fmt;
  if (!read_attr_string(c, root, "format", "/", fmt) || fmt != kFormat)
    throw InputError(path, "HDF5 file but not a lipbench store (root attribute format is '" + fmt +
                               "', expected '" + kFormat + "')");
  if (!has_attr(c, root, "format_version", "/")) c.bad("/", "missing root attribute format_version");
  double ver = read_attr_numbers(c, root, "format_version", "/", 1, true)[0];
  if (ver != kFormatVersion)
    c.bad("/", "format_version " + number_text(ver) + " is not supported (this lipbench reads " +
                   std::to_string(kFormatVersion) + ")");
  return s;
}

double read_fps(const Ctx& c, hid_t loc, const std::string& obj) {
  double fps = read_attr_numbers(c, loc, "fps", obj, 1, false)[0];
  if (!std::isfinite(fps) || fps <= 0 || fps > 10000) c.bad(obj, "fps " + std::to_string(fps) + " is not a valid frame rate");
  return fps;
}

Template read_template(const Ctx& c, hid_t templates, const Member& m) {
  const std::string obj = "/templates/" + m.name;
  DsInfo d = dataset_info(c, open_member(c, templates, m, H5I_DATASET, obj), obj);
  if (d.cls != H5T_FLOAT) c.bad(obj, "template must be a float array");
  if (d.dims.size() != 2 || d.dims[1] != 3) c.bad(obj, "template must have shape (V, 3), got " + shape_string(d.dims));
  if (d.dims[0] < 1 || d.dims[0] > static_cast<hsize_t>(kStoreMaxVertices))
    c.bad(obj, dims_limit_message("vertex count", d.dims[0], kStoreMaxVertices));
  Template t;
  t.subject = m.name;
  t.vertices = static_cast<int64_t>(d.dims[0]);
  t.positions = read_floats(c, d, obj);
  check_finite(c, t.positions, 0, obj, "coordinate");  // a non-finite double is non-finite here too
  if (H5Tget_size(d.type.get()) > sizeof(float)) {
    // Stored wider than float32 (a float64 source template): keep it unrounded for the metrics.
    t.positions_f64.resize(t.positions.size());
    read_all(c, d, H5T_NATIVE_DOUBLE, t.positions_f64.data(), obj);
  } else {
    t.widen_positions();
  }
  return t;
}

std::map<std::string, Template> read_templates(const Ctx& c, hid_t root) {
  std::map<std::string, Template> out;
  Hid g = open_optional(c, root, "templates", H5I_GROUP, "/templates");
  if (!g.valid()) return out;
  for (const Member& m : members(c, g.get(), "/templates")) out.emplace(m.name, read_template(c, g.get(), m));
  return out;
}

Sequence read_sequence(const Ctx& c, hid_t subject_group, const std::string& subject, const Member& m,
                       const Template* tpl, double root_fps) {
  const std::string obj = "/sequences/" + subject + "/" + m.name;
  Hid g = open_member(c, subject_group, m, H5I_GROUP, obj);
  Sequence s;
  s.subject = subject;
  s.sentence = m.name;
  s.id = subject + "_" + m.name;
  s.source = c.path;
  if (has_attr(c, g.get(), "fps", obj)) s.fps = read_fps(c, g.get(), obj);
  else if (root_fps > 0) s.fps = root_fps;
  else c.bad(obj, "no fps attribute (and no root fps)");

  const std::string vobj = obj + "/vertices";
  Hid vds = open_optional(c, g.get(), "vertices", H5I_DATASET, vobj);
  if (!vds.valid()) c.bad(vobj, "missing");
  DsInfo d = dataset_info(c, std::move(vds), vobj);
  if (d.cls != H5T_FLOAT) c.bad(vobj, "vertices must be a float array");
  if (d.dims.size() != 3 || d.dims[2] != 3)
    c.bad(vobj, "vertices must be 3-D with shape (T, V, 3), got " + shape_string(d.dims));
  if (d.dims[0] > static_cast<hsize_t>(kStoreMaxFrames)) c.bad(vobj, dims_limit_message("frame count", d.dims[0], kStoreMaxFrames));
  if (d.dims[1] < 1 || d.dims[1] > static_cast<hsize_t>(kStoreMaxVertices))
    c.bad(vobj, dims_limit_message("vertex count", d.dims[1], kStoreMaxVertices));
  const auto T = static_cast<int64_t>(d.dims[0]), V = static_cast<int64_t>(d.dims[1]);
  if (tpl != nullptr && tpl->vertices != V)
    c.bad(vobj, std::to_string(V) + " vertices per frame but the template /templates/" + subject + " has " +
                    std::to_string(tpl->vertices));
  std::vector<float> buf = read_floats(c, d, vobj);
  check_finite(c, buf, static_cast<uint64_t>(V) * 3, vobj, "index");
  s.vertices = VertexArray::from_vector(std::move(buf), T, V);

  const std::string aobj = obj + "/audio";
  Hid ads = open_optional(c, g.get(), "audio", H5I_DATASET, aobj);
  if (ads.valid()) {
    DsInfo a = dataset_info(c, std::move(ads), aobj);
    if (a.cls != H5T_FLOAT || a.dims.size() != 1) c.bad(aobj, "audio must be a 1-D float array, got " + shape_string(a.dims));
    if (a.dims[0] > static_cast<hsize_t>(kStoreMaxAudioSamples))
      c.bad(aobj, dims_limit_message("sample count", a.dims[0], kStoreMaxAudioSamples));
    if (!has_attr(c, g.get(), "sample_rate", obj)) c.bad(obj, "audio without a sample_rate attribute");
    double sr = read_attr_numbers(c, g.get(), "sample_rate", obj, 1, true)[0];
    if (sr < 1 || sr > 10'000'000) c.bad(obj, "sample_rate " + std::to_string(sr) + " is not valid");
    s.sample_rate = static_cast<int>(sr);
    s.audio = read_floats(c, a, aobj);
    check_finite(c, s.audio, 0, aobj, "sample");
  }
  return s;
}

double read_root_fps(const Ctx& c, hid_t root) {
  return has_attr(c, root, "fps", "/") ? read_fps(c, root, "/") : 0.0;
}

std::vector<std::string> read_strings(const Ctx& c, const DsInfo& d, const std::string& obj) {
  if (d.cls != H5T_STRING || d.dims.size() != 1) c.bad(obj, "must be a 1-D array of strings, got " + shape_string(d.dims));
  if (d.dims[0] > static_cast<hsize_t>(kMaxSplitEntries))
    c.bad(obj, dims_limit_message("entry count", d.dims[0], kMaxSplitEntries));
  const size_t n = d.dims[0];
  std::vector<std::string> out;
  out.reserve(n);
  if (n == 0) return out;
  htri_t var = H5Tis_variable_str(d.type.get());
  if (var < 0) c.fail(obj, "cannot read type");
  if (var > 0) {
    check_plausible(c, d, n * 16, obj);  // a heap reference per entry
    Hid mt = c.id(H5Tcopy(H5T_C_S1), H5Tclose, obj, "cannot read");
    c.ok(H5Tset_size(mt.get(), H5T_VARIABLE), obj, "cannot read");
    c.ok(H5Tset_cset(mt.get(), H5Tget_cset(d.type.get())), obj, "cannot read");
    std::vector<char*> ptrs(n, nullptr);
    read_all(c, d, mt.get(), ptrs.data(), obj);
    for (char* p : ptrs) out.emplace_back(p != nullptr ? std::string(p, strnlen(p, kMaxStringBytes)) : std::string());
#if H5_VERSION_GE(1, 12, 0)
    H5Treclaim(mt.get(), d.space.get(), H5P_DEFAULT, ptrs.data());
#else
    H5Dvlen_reclaim(mt.get(), d.space.get(), H5P_DEFAULT, ptrs.data());
#endif
  } else {
    size_t w = H5Tget_size(d.type.get());
    if (w == 0 || w > static_cast<size_t>(kMaxStringBytes)) c.bad(obj, "string width is not valid");
    check_plausible(c, d, n * w, obj);
    std::string buf(n * w, '\0');
    read_all(c, d, d.type.get(), buf.data(), obj);
    for (size_t i = 0; i < n; ++i) {
      const char* p = buf.data() + i * w;
      std::string v(p, strnlen(p, w));
      if (H5Tget_strpad(d.type.get()) == H5T_STR_SPACEPAD)
        while (!v.empty() && v.back() == ' ') v.pop_back();
      out.push_back(std::move(v));
    }
  }
  return out;
}

/// The subjects' V when all templates agree, else 0 (index checks against V then skipped).
int64_t common_vertex_count(const std::map<std::string, Template>& templates) {
  int64_t v = 0;
  for (const auto& [s, t] : templates) {
    if (v != 0 && v != t.vertices) return 0;
    v = t.vertices;
  }
  return v;
}

void read_regions(const Ctx& c, hid_t root, Dataset& out) {
  Hid g = open_optional(c, root, "regions", H5I_GROUP, "/regions");
  if (!g.valid()) return;
  const int64_t V = common_vertex_count(out.templates);
  if (has_attr(c, g.get(), "source", "/regions")) out.regions_source = require_attr_string(c, g.get(), "source", "/regions");
  if (has_attr(c, g.get(), "lip_pair", "/regions")) {
    auto lp = read_attr_numbers(c, g.get(), "lip_pair", "/regions", 2, true);
    for (double x : lp)
      if (x < 0 || x > std::numeric_limits<int32_t>::max() || (V > 0 && x >= static_cast<double>(V)))
        c.bad("/regions", "lip_pair index " + number_text(x) + " is out of range");
    out.lip_pair = LipPair{static_cast<int32_t>(lp[0]), static_cast<int32_t>(lp[1])};
  }
  for (const Member& m : members(c, g.get(), "/regions")) {
    const std::string obj = "/regions/" + m.name;
    DsInfo d = dataset_info(c, open_member(c, g.get(), m, H5I_DATASET, obj), obj);
    if (d.cls != H5T_INTEGER || d.dims.size() != 1) c.bad(obj, "region must be a 1-D integer array, got " + shape_string(d.dims));
    if (d.dims[0] > static_cast<hsize_t>(kStoreMaxVertices))
      c.bad(obj, dims_limit_message("index count", d.dims[0], kStoreMaxVertices));
    std::vector<int64_t> raw = read_ints(c, d, obj);
    const auto raw_size = static_cast<int64_t>(raw.size());
    Region r = Region::from_indices(m.name, std::move(raw), c.path);
    if (V > 0 && !r.indices.empty() && r.indices.back() >= V)
      c.bad(obj, "index " + std::to_string(r.indices.back()) + " is out of range for " + std::to_string(V) + " vertices");
    r.original_size = raw_size;
    if (has_attr(c, d.ds.get(), "original_size", obj)) {
      double os = read_attr_numbers(c, d.ds.get(), "original_size", obj, 1, true)[0];
      if (os < static_cast<double>(r.indices.size()) || os > 1e12)
        c.bad(obj, "original_size " + number_text(os) + (os > 1e12 ? " is too large" : " is smaller than the region"));
      r.original_size = static_cast<int64_t>(os);
    }
    r.source = out.regions_source.empty() ? c.path : out.regions_source;
    out.regions.emplace(m.name, std::move(r));
  }
}

void read_faces(const Ctx& c, hid_t root, Dataset& out) {
  Hid g = open_optional(c, root, "mesh", H5I_GROUP, "/mesh");
  if (!g.valid()) return;
  Hid f = open_optional(c, g.get(), "faces", H5I_DATASET, "/mesh/faces");
  if (!f.valid()) return;
  const std::string obj = "/mesh/faces";
  DsInfo d = dataset_info(c, std::move(f), obj);
  if (d.cls != H5T_INTEGER || d.dims.size() != 2 || d.dims[1] != 3)
    c.bad(obj, "faces must be an integer array of shape (F, 3), got " + shape_string(d.dims));
  if (d.dims[0] > static_cast<hsize_t>(kMaxFaces)) c.bad(obj, dims_limit_message("face count", d.dims[0], kMaxFaces));
  std::vector<int64_t> raw = read_ints(c, d, obj);
  const int64_t V = common_vertex_count(out.templates);
  out.faces.resize(d.dims[0]);
  for (size_t i = 0; i < raw.size(); ++i) {
    if (raw[i] < 0 || raw[i] > std::numeric_limits<int32_t>::max() || (V > 0 && raw[i] >= V))
      c.bad(obj, "face " + std::to_string(i / 3) + " has vertex index " + std::to_string(raw[i]) + " out of range");
    out.faces[i / 3][i % 3] = static_cast<int32_t>(raw[i]);
  }
}

void read_splits(const Ctx& c, hid_t root, Dataset& out) {
  Hid g = open_optional(c, root, "splits", H5I_GROUP, "/splits");
  if (!g.valid()) return;
  for (const Member& m : members(c, g.get(), "/splits")) {
    const std::string obj = "/splits/" + m.name;
    DsInfo d = dataset_info(c, open_member(c, g.get(), m, H5I_DATASET, obj), obj);
    std::vector<std::string> ids = read_strings(c, d, obj);
    out.splits[m.name] = std::set<std::string>(ids.begin(), ids.end());
  }
}

}  // namespace

// ------------------------------------------------------------------------------------------ public

void write_store(const std::string& path, const Dataset& d, const StoreWriteOptions& opt) {
  silence_hdf5();
  check_writable(path, d, opt);
  AtomicFile out(path);
  {
    // Create the temporary file ourselves first: the OS error (missing folder, read-only folder)
    // is clearer than HDF5's.
    int fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw IOError(path, std::string("cannot create: ") + std::strerror(errno));
    ::close(fd);
  }
  const Ctx c{path, true, 0};
  {
    Hid fapl = c.id(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "", "cannot create");
    c.ok(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), "", "cannot create");
    Hid file = c.id(H5Fcreate(out.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose, "",
                    "cannot create HDF5 file");
    hid_t root = file.get();
    write_attr_string(c, root, "format", kFormat, "/");
    write_attr_int(c, root, "format_version", kFormatVersion, "/");
    write_attr_string(c, root, "source", opt.source, "/");
    write_attr_string(c, root, "creator", std::string("lipbench ") + kVersion, "/");
    write_attr_string(c, root, "layout", d.layout, "/");
    if (d.fps > 0 && std::isfinite(d.fps)) write_attr_double(c, root, "fps", d.fps, "/");

    {
      Hid seqs = make_group(c, root, "sequences", "/sequences");
      std::map<std::string, std::vector<const Sequence*>> by_subject;
      for (const auto& [id, s] : d.sequences) by_subject[s.subject].push_back(&s);
      for (const auto& [subject, list] : by_subject) {
        const std::string obj = "/sequences/" + subject;
        Hid sg = make_group(c, seqs.get(), subject, obj);
        for (const Sequence* s : list) {
          check_interrupted();
          write_sequence(c, sg.get(), *s, obj, opt.compression);
          if (opt.on_sequence) opt.on_sequence(*s);
        }
      }
    }
    if (!d.templates.empty()) {
      Hid g = make_group(c, root, "templates", "/templates");
      for (const auto& [subject, t] : d.templates) {
        // float64 only when the source had digits float32 lacks, so that the store's FDD equals
        // the source's; float32 sources are written as float32, as before.
        const bool f64 = has_f64_digits(t);
        DatasetSpec s;
        s.file_type = f64 ? H5T_IEEE_F64LE : H5T_IEEE_F32LE;
        s.mem_type = f64 ? H5T_NATIVE_DOUBLE : H5T_NATIVE_FLOAT;
        s.dims = {static_cast<hsize_t>(t.vertices), 3};
        write_dataset(c, g.get(), subject, "/templates/" + subject, s,
                      f64 ? static_cast<const void*>(t.positions_f64.data()) : t.positions.data());
      }
    }
    if (!d.regions.empty() || d.lip_pair || !d.regions_source.empty()) {
      Hid g = make_group(c, root, "regions", "/regions");
      for (const auto& [name, r] : d.regions) {
        const std::string obj = "/regions/" + name;
        DatasetSpec s;
        s.file_type = H5T_STD_I32LE;
        s.mem_type = H5T_NATIVE_INT32;
        s.dims = {static_cast<hsize_t>(r.indices.size())};
        write_dataset(c, g.get(), name, obj, s, r.indices.data());
        Hid ds = c.id(H5Dopen2(g.get(), name.c_str(), H5P_DEFAULT), H5Dclose, obj, "cannot reopen");
        int64_t os = std::max<int64_t>(r.original_size, static_cast<int64_t>(r.indices.size()));
        write_attr(c, ds.get(), "original_size", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, &os, obj);
      }
      if (d.lip_pair) {
        const int32_t lp[2] = {d.lip_pair->upper, d.lip_pair->lower};
        write_attr(c, g.get(), "lip_pair", H5T_STD_I32LE, H5T_NATIVE_INT32, {2}, lp, "/regions");
      }
      if (!d.regions_source.empty()) write_attr_string(c, g.get(), "source", d.regions_source, "/regions");
    }
    if (!d.faces.empty()) {
      Hid g = make_group(c, root, "mesh", "/mesh");
      DatasetSpec s;
      s.file_type = H5T_STD_I32LE;
      s.mem_type = H5T_NATIVE_INT32;
      s.dims = {static_cast<hsize_t>(d.faces.size()), 3};
      static_assert(sizeof(std::array<int32_t, 3>) == 3 * sizeof(int32_t));
      write_dataset(c, g.get(), "faces", "/mesh/faces", s, d.faces.data());
    }
    if (!d.splits.empty()) {
      Hid g = make_group(c, root, "splits", "/splits");
      for (const auto& [name, ids] : d.splits)
        write_strings(c, g.get(), name, "/splits/" + name, std::vector<std::string>(ids.begin(), ids.end()));
    }
    if (file.close() < 0) c.fail("", "cannot write");
  }
  out.commit();
}

Dataset read_store(const std::string& path) {
  Store st = open_store(path);
  const Ctx& c = st.ctx;
  hid_t root = st.file.get();
  Dataset d;
  d.path = path;
  d.layout = "h5";
  d.fps = read_root_fps(c, root);
  d.templates = read_templates(c, root);
  read_regions(c, root, d);
  read_faces(c, root, d);
  read_splits(c, root, d);
  Hid seqs = open_optional(c, root, "sequences", H5I_GROUP, "/sequences");
  if (seqs.valid()) {
    for (const Member& subj : members(c, seqs.get(), "/sequences")) {
      const std::string obj = "/sequences/" + subj.name;
      Hid sg = open_member(c, seqs.get(), subj, H5I_GROUP, obj);
      auto t = d.templates.find(subj.name);
      const Template* tpl = t == d.templates.end() ? nullptr : &t->second;
      for (const Member& sen : members(c, sg.get(), obj)) {
        Sequence s = read_sequence(c, sg.get(), subj.name, sen, tpl, d.fps);
        std::string id = s.id;
        if (!d.sequences.emplace(id, std::move(s)).second)
          c.bad(obj + "/" + sen.name, "two sequences have the id '" + id + "'");
      }
    }
  }
  if (d.fps <= 0 && !d.sequences.empty()) d.fps = d.sequences.begin()->second.fps;
  return d;
}

bool is_store(const std::string& path) noexcept {
  try {
    silence_hdf5();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return false;
#if H5_VERSION_GE(1, 12, 0)
    if (H5Fis_accessible(path.c_str(), H5P_DEFAULT) <= 0) return false;
#else
    if (H5Fis_hdf5(path.c_str()) <= 0) return false;
#endif
    Store s = open_hdf5(path);
    std::string fmt;
    return has_attr(s.ctx, s.file.get(), "format", "/") &&
           read_attr_string(s.ctx, s.file.get(), "format", "/", fmt) && fmt == kFormat;
  } catch (...) {
    return false;
  }
}

std::vector<std::string> store_sequence_ids(const std::string& path) {
  Store st = open_store(path);
  const Ctx& c = st.ctx;
  std::vector<std::string> ids;
  Hid seqs = open_optional(c, st.file.get(), "sequences", H5I_GROUP, "/sequences");
  if (!seqs.valid()) return ids;
  for (const Member& subj : members(c, seqs.get(), "/sequences")) {
    const std::string obj = "/sequences/" + subj.name;
    Hid sg = open_member(c, seqs.get(), subj, H5I_GROUP, obj);
    for (const Member& sen : members(c, sg.get(), obj)) ids.push_back(subj.name + "_" + sen.name);
  }
  std::sort(ids.begin(), ids.end());
  if (auto dup = std::adjacent_find(ids.begin(), ids.end()); dup != ids.end())
    c.bad("/sequences", "two sequences have the id '" + *dup + "'");
  return ids;
}

Sequence read_store_sequence(const std::string& path, const std::string& id) {
  Store st = open_store(path);
  const Ctx& c = st.ctx;
  hid_t root = st.file.get();
  Hid seqs = open_optional(c, root, "sequences", H5I_GROUP, "/sequences");
  if (seqs.valid()) {
    for (const Member& subj : members(c, seqs.get(), "/sequences")) {
      if (id.size() <= subj.name.size() + 1 || id.compare(0, subj.name.size() + 1, subj.name + "_") != 0) continue;
      const std::string obj = "/sequences/" + subj.name;
      Hid sg = open_member(c, seqs.get(), subj, H5I_GROUP, obj);
      const std::string sentence = id.substr(subj.name.size() + 1);
      htri_t e = H5Lexists(sg.get(), sentence.c_str(), H5P_DEFAULT);
      if (e < 0) c.fail(obj, "cannot look up");
      if (e == 0) continue;
      LinkInfo li{};
      c.ok(H5Lget_info(sg.get(), sentence.c_str(), &li, H5P_DEFAULT), obj + "/" + sentence, "cannot read link");
      std::optional<Template> tpl;
      Hid tg = open_optional(c, root, "templates", H5I_GROUP, "/templates");
      if (tg.valid()) {
        htri_t te = H5Lexists(tg.get(), subj.name.c_str(), H5P_DEFAULT);
        if (te < 0) c.fail("/templates", "cannot look up");
        if (te > 0) {
          LinkInfo tli{};
          c.ok(H5Lget_info(tg.get(), subj.name.c_str(), &tli, H5P_DEFAULT), "/templates/" + subj.name, "cannot read link");
          tpl = read_template(c, tg.get(), Member{subj.name, tli.type});
        }
      }
      return read_sequence(c, sg.get(), subj.name, Member{sentence, li.type}, tpl ? &*tpl : nullptr,
                           read_root_fps(c, root));
    }
  }
  throw InputError(path, "no sequence '" + id + "' in the store");
}

}  // namespace lipbench::io
