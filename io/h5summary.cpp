#include "io/h5summary.hpp"

#include <cmath>
#include <vector>

#include "io/h5file.hpp"

namespace lipbench::io {
namespace {

using h5::AttrInfo;
using h5::Ctx;
using h5::Hid;
using h5::Member;

/// `s` with every byte that does not belong to a well-formed UTF-8 sequence replaced by U+FFFD.
/// HDF5 names and strings are arbitrary bytes (ASCII-tagged strings are often latin1); the
/// summary is JSON, and nlohmann::json refuses to print invalid UTF-8 (found by fuzz_h5attrs).
std::string utf8_or_replacement(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    size_t len = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the second byte
    if (c < 0x80) len = 1;
    else if (c >= 0xC2 && c <= 0xDF) len = 2;
    else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;  // no overlong forms
      if (c == 0xED) hi = 0x9F;  // no surrogates
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;  // nothing above U+10FFFF
    }
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) {
      const unsigned char b = p[i + k];
      ok = k == 1 ? (b >= lo && b <= hi) : (b >= 0x80 && b <= 0xBF);
    }
    if (ok) {
      out.append(s, i, len);
      i += len;
    } else {
      out += "\xEF\xBF\xBD";  // U+FFFD
      ++i;
    }
  }
  return out;
}

std::string dtype_name(hid_t t) {
  switch (H5Tget_class(t)) {
    case H5T_FLOAT: return "float" + std::to_string(8 * H5Tget_size(t));
    case H5T_INTEGER:
      return std::string(H5Tget_sign(t) == H5T_SGN_NONE ? "uint" : "int") + std::to_string(8 * H5Tget_size(t));
    case H5T_STRING: {
      htri_t var = H5Tis_variable_str(t);
      return var > 0 ? "string" : "string" + std::to_string(H5Tget_size(t));
    }
    case H5T_COMPOUND: return "compound";
    case H5T_ENUM: return "enum";
    case H5T_ARRAY: return "array";
    case H5T_VLEN: return "vlen";
    case H5T_OPAQUE: return "opaque";
    case H5T_BITFIELD: return "bitfield";
    case H5T_REFERENCE: return "reference";
    case H5T_TIME: return "time";
    default: return "unknown";
  }
}

nlohmann::json space_shape(hid_t space) {
  nlohmann::json shape = nlohmann::json::array();
  int rank = H5Sget_simple_extent_ndims(space);
  if (rank <= 0 || rank > H5S_MAX_RANK) return shape;
  std::vector<hsize_t> dims(static_cast<size_t>(rank));
  if (H5Sget_simple_extent_dims(space, dims.data(), nullptr) >= 0)
    for (hsize_t d : dims) shape.push_back(d);
  return shape;
}

nlohmann::json summarize_attributes(const Ctx& c, hid_t obj_id, const std::string& obj) {
  nlohmann::json attrs = nlohmann::json::object();
  std::vector<std::string> names;
  hsize_t idx = 0;
  herr_t r = H5Aiterate2(
      obj_id, H5_INDEX_NAME, H5_ITER_INC, &idx,
      [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
        auto* v = static_cast<std::vector<std::string>*>(data);
        v->emplace_back(name);
        return v->size() >= 1000 ? 1 : 0;  // enough for a summary
      },
      &names);
  if (r < 0) c.fail(obj, "cannot read attributes");
  for (const std::string& name : names) {
    AttrInfo a = h5::open_attr(c, obj_id, name.c_str(), obj);
    std::string s;
    if (a.cls == H5T_STRING && a.npoints == 1 && h5::read_attr_string(c, obj_id, name.c_str(), obj, s)) {
      attrs[utf8_or_replacement(name)] = utf8_or_replacement(s);
    } else if ((a.cls == H5T_INTEGER || a.cls == H5T_FLOAT) && a.npoints >= 1 && a.npoints <= 16) {
      std::vector<double> v(static_cast<size_t>(a.npoints));
      c.ok(H5Aread(a.attr.get(), H5T_NATIVE_DOUBLE, v.data()), obj, "cannot read attribute");
      nlohmann::json jv = nlohmann::json::array();
      for (double x : v) {
        if (a.cls == H5T_INTEGER && std::fabs(x) < 9.2e18) jv.push_back(static_cast<int64_t>(x));
        else if (a.cls == H5T_INTEGER) jv.push_back(x);  // beyond int64 (uint64): as double
        else if (std::isfinite(x)) jv.push_back(x);
        else jv.push_back(std::isnan(x) ? "nan" : (x > 0 ? "inf" : "-inf"));
      }
      const bool scalar = H5Sget_simple_extent_type(a.space.get()) == H5S_SCALAR;
      attrs[utf8_or_replacement(name)] = scalar ? jv[0] : jv;
    } else {
      attrs[utf8_or_replacement(name)] = {{"shape", space_shape(a.space.get())}, {"dtype", dtype_name(a.type.get())}};
    }
  }
  return attrs;
}

const char* filter_name(H5Z_filter_t f) {
  switch (f) {
    case H5Z_FILTER_DEFLATE: return "gzip";
    case H5Z_FILTER_SHUFFLE: return "shuffle";
    case H5Z_FILTER_FLETCHER32: return "fletcher32";
    case H5Z_FILTER_SZIP: return "szip";
    case H5Z_FILTER_NBIT: return "nbit";
    case H5Z_FILTER_SCALEOFFSET: return "scaleoffset";
    case 32000: return "lzf";
    default: return nullptr;
  }
}

struct SummaryBudget {
  int nodes = 0;
  bool truncated = false;
};
constexpr int kSummaryMaxNodes = 20000;
constexpr int kSummaryMaxDepth = 32;

nlohmann::json summarize(const Ctx& c, hid_t obj_id, const std::string& obj, int depth, SummaryBudget& b) {
  nlohmann::json node;
  H5I_type_t t = H5Iget_type(obj_id);
  if (t == H5I_DATASET) {
    node["type"] = "dataset";
    Hid type = c.id(H5Dget_type(obj_id), H5Tclose, obj, "cannot read type");
    Hid space = c.id(H5Dget_space(obj_id), H5Sclose, obj, "cannot read shape");
    node["shape"] = space_shape(space.get());
    node["dtype"] = dtype_name(type.get());
    Hid dcpl = c.id(H5Dget_create_plist(obj_id), H5Pclose, obj, "cannot read properties");
    if (H5Pget_layout(dcpl.get()) == H5D_CHUNKED) {
      hsize_t chunk[H5S_MAX_RANK];
      int r = H5Pget_chunk(dcpl.get(), H5S_MAX_RANK, chunk);
      nlohmann::json ch = nlohmann::json::array();
      for (int i = 0; i < r; ++i) ch.push_back(chunk[i]);
      node["chunks"] = ch;
    }
    nlohmann::json filters = nlohmann::json::array();
    int nf = H5Pget_nfilters(dcpl.get());
    for (int i = 0; i < nf; ++i) {
      unsigned flags = 0, cfg = 0;
      size_t ncd = 0;
      H5Z_filter_t f = H5Pget_filter2(dcpl.get(), static_cast<unsigned>(i), &flags, &ncd, nullptr, 0, nullptr, &cfg);
      const char* fn = filter_name(f);
      filters.push_back(fn != nullptr ? std::string(fn) : "filter " + std::to_string(f));
    }
    node["filters"] = filters;
  } else if (t == H5I_GROUP) {
    node["type"] = "group";
    nlohmann::json mem = nlohmann::json::object();
    if (depth >= kSummaryMaxDepth) {
      b.truncated = true;
    } else {
      for (const Member& m : h5::members(c, obj_id, obj)) {
        if (++b.nodes > kSummaryMaxNodes) {
          b.truncated = true;
          break;
        }
        const std::string child = h5::join(obj, m.name);
        if (m.type != H5L_TYPE_HARD) {
          mem[utf8_or_replacement(m.name)] = {{"type", h5::link_kind(m.type)}};
          continue;
        }
        Hid o = c.id(H5Oopen(obj_id, m.name.c_str(), H5P_DEFAULT), H5Oclose, child, "cannot open");
        mem[utf8_or_replacement(m.name)] = summarize(c, o.get(), child, depth + 1, b);
      }
    }
    node["members"] = mem;
  } else {
    node["type"] = t == H5I_DATATYPE ? "datatype" : "other";
  }
  node["attributes"] = summarize_attributes(c, obj_id, obj);
  return node;
}

}  // namespace

nlohmann::json h5_summary(const std::string& path) {
  h5::Store st = h5::open_hdf5(path);
  SummaryBudget b;
  Hid root = st.ctx.id(H5Gopen2(st.file.get(), "/", H5P_DEFAULT), H5Gclose, "/", "cannot open");
  nlohmann::json j = summarize(st.ctx, root.get(), "/", 0, b);
  if (b.truncated) j["truncated"] = true;
  return j;
}

}  // namespace lipbench::io
