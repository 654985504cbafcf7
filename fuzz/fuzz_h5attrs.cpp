// libFuzzer target: attribute reading of lipbench .h5 stores (io/h5store.hpp: is_store,
// read_store, store_sequence_ids, read_store_sequence, h5_summary).
//
// The input is not an HDF5 file: mutating HDF5's on-disk bytes mostly exercises libhdf5's own
// parser (which lipbench does not own). Instead the input describes a store — which of the
// well-formed root attributes to write, then up to 16 attributes of fuzzer-chosen name, place,
// datatype (vlen/fixed strings of every padding and charset, integers and floats of every size
// and byte order, compound, enum, opaque, array, vlen, bitfield), dataspace (scalar, null, 1-D,
// 2-D, empty) and raw value bytes — and the harness writes it with the HDF5 C API, so that every
// attribute lipbench reads (format, format_version, fps, sample_rate, lip_pair, source,
// original_size, and any attribute in a summary) can take every shape and value.
#include <fuzzer/FuzzedDataProvider.h>
#include <hdf5.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "io/h5store.hpp"

namespace {

struct H {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  H(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  H(const H&) = delete;
  H& operator=(const H&) = delete;
  ~H() {
    if (id >= 0) close(id);
  }
};

hid_t make_type(FuzzedDataProvider& in, int& kind) {
  kind = in.ConsumeIntegralInRange<int>(0, 9);
  switch (kind) {
    case 0: {  // variable-length string
      hid_t t = H5Tcopy(H5T_C_S1);
      H5Tset_size(t, H5T_VARIABLE);
      H5Tset_cset(t, in.ConsumeBool() ? H5T_CSET_UTF8 : H5T_CSET_ASCII);
      return t;
    }
    case 1: {  // fixed-length string
      hid_t t = H5Tcopy(H5T_C_S1);
      H5Tset_size(t, in.ConsumeIntegralInRange<size_t>(1, 300));
      const H5T_str_t pads[] = {H5T_STR_NULLTERM, H5T_STR_NULLPAD, H5T_STR_SPACEPAD};
      H5Tset_strpad(t, pads[in.ConsumeIntegralInRange<int>(0, 2)]);
      H5Tset_cset(t, in.ConsumeBool() ? H5T_CSET_UTF8 : H5T_CSET_ASCII);
      return t;
    }
    case 2: {
      const hid_t ints[] = {H5T_STD_I8LE, H5T_STD_I16LE, H5T_STD_I32LE, H5T_STD_I64LE, H5T_STD_U8LE,
                            H5T_STD_U16LE, H5T_STD_U32LE, H5T_STD_U64LE, H5T_STD_I32BE, H5T_STD_I64BE,
                            H5T_STD_U64BE, H5T_STD_U32BE};
      return H5Tcopy(ints[in.ConsumeIntegralInRange<int>(0, 11)]);
    }
    case 3: {
      const hid_t floats[] = {H5T_IEEE_F32LE, H5T_IEEE_F64LE, H5T_IEEE_F32BE, H5T_IEEE_F64BE};
      return H5Tcopy(floats[in.ConsumeIntegralInRange<int>(0, 3)]);
    }
    case 4: {
      hid_t t = H5Tcreate(H5T_COMPOUND, 12);
      H5Tinsert(t, "a", 0, H5T_STD_I32LE);
      H5Tinsert(t, "b", 4, H5T_IEEE_F64LE);
      return t;
    }
    case 5: {
      hid_t t = H5Tenum_create(H5T_STD_I32LE);
      int v0 = 0, v1 = 1;
      H5Tenum_insert(t, "zero", &v0);
      H5Tenum_insert(t, "one", &v1);
      return t;
    }
    case 6: {
      hid_t t = H5Tcreate(H5T_OPAQUE, in.ConsumeIntegralInRange<size_t>(1, 16));
      H5Tset_tag(t, "fuzz");
      return t;
    }
    case 7: {
      const hsize_t dims[1] = {in.ConsumeIntegralInRange<hsize_t>(1, 4)};
      return H5Tarray_create2(in.ConsumeBool() ? H5T_STD_I32LE : H5T_IEEE_F64LE, 1, dims);
    }
    case 8: return H5Tvlen_create(H5T_STD_I32LE);
    default: return H5Tcopy(H5T_STD_B8LE);
  }
}

hid_t make_space(FuzzedDataProvider& in, hssize_t& npoints) {
  switch (in.ConsumeIntegralInRange<int>(0, 4)) {
    case 0:
    case 1: npoints = 1; return H5Screate(H5S_SCALAR);
    case 2: npoints = 0; return H5Screate(H5S_NULL);
    case 3: {
      const hsize_t d[1] = {in.ConsumeIntegralInRange<hsize_t>(0, 20)};
      npoints = static_cast<hssize_t>(d[0]);
      return H5Screate_simple(1, d, nullptr);
    }
    default: {
      const hsize_t d[2] = {in.ConsumeIntegralInRange<hsize_t>(0, 4), in.ConsumeIntegralInRange<hsize_t>(0, 4)};
      npoints = static_cast<hssize_t>(d[0] * d[1]);
      return H5Screate_simple(2, d, nullptr);
    }
  }
}

void write_attribute(FuzzedDataProvider& in, hid_t loc, const std::string& name) {
  int kind = 0;
  H type(make_type(in, kind), H5Tclose);
  hssize_t npoints = 0;
  H space(make_space(in, npoints), H5Sclose);
  if (type.id < 0 || space.id < 0) return;
  H attr(H5Acreate2(loc, name.c_str(), type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (attr.id < 0 || npoints == 0) return;
  const auto n = static_cast<size_t>(npoints);
  if (kind == 0) {  // vlen strings: pointers to NUL-terminated text
    std::vector<std::string> s(n);
    std::vector<const char*> p(n);
    for (size_t i = 0; i < n; ++i) {
      s[i] = in.ConsumeRandomLengthString(64);
      p[i] = in.ConsumeBool() ? s[i].c_str() : nullptr;
    }
    H5Awrite(attr.id, type.id, p.data());
  } else if (kind == 8) {  // vlen int32 sequences
    std::vector<std::vector<int32_t>> v(n);
    std::vector<hvl_t> h(n);
    for (size_t i = 0; i < n; ++i) {
      v[i].resize(in.ConsumeIntegralInRange<size_t>(0, 3));
      for (auto& x : v[i]) x = in.ConsumeIntegral<int32_t>();
      h[i].len = v[i].size();
      h[i].p = v[i].data();
    }
    H5Awrite(attr.id, type.id, h.data());
  } else {  // raw bytes of the element type, as the fuzzer gives them
    std::vector<uint8_t> buf(n * H5Tget_size(type.id), 0);
    std::vector<uint8_t> b = in.ConsumeBytes<uint8_t>(buf.size());
    if (!b.empty()) std::memcpy(buf.data(), b.data(), b.size());
    H5Awrite(attr.id, type.id, buf.data());
  }
}

void write_string_attr(hid_t loc, const char* name, const char* value) {
  H t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.id, H5T_VARIABLE);
  H5Tset_cset(t.id, H5T_CSET_UTF8);
  H s(H5Screate(H5S_SCALAR), H5Sclose);
  H a(H5Acreate2(loc, name, t.id, s.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Awrite(a.id, t.id, &value);
}

template <class T>
void write_num_attr(hid_t loc, const char* name, hid_t type, T v) {
  H s(H5Screate(H5S_SCALAR), H5Sclose);
  H a(H5Acreate2(loc, name, type, s.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Awrite(a.id, type, &v);
}

hid_t write_dataset(hid_t loc, const char* name, hid_t type, std::vector<hsize_t> dims, const void* data) {
  H s(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  hid_t d = H5Dcreate2(loc, name, type, s.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  return d;
}

/// Builds the store described by the input; false when HDF5 could not create the file.
bool build_store(FuzzedDataProvider& in, const std::string& path) {
  const auto flags = in.ConsumeIntegral<uint8_t>();
  H file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (file.id < 0) return false;
  if (flags & 1) write_string_attr(file.id, "format", "lipbench-store");
  if (flags & 2) write_num_attr<int32_t>(file.id, "format_version", H5T_NATIVE_INT32, 1);
  if (flags & 4) write_num_attr<double>(file.id, "fps", H5T_NATIVE_DOUBLE, 30.0);
  H seqs(H5Gcreate2(file.id, "sequences", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  H subj(H5Gcreate2(seqs.id, "s", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  H sent(H5Gcreate2(subj.id, "t", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  const float verts[3] = {0.f, 1.f, 2.f};
  H vds(write_dataset(sent.id, "vertices", H5T_NATIVE_FLOAT, {1, 1, 3}, verts), H5Dclose);
  if (flags & 8) write_num_attr<double>(sent.id, "fps", H5T_NATIVE_DOUBLE, 30.0);
  if (flags & 16) {
    const float audio[4] = {0.f, 0.1f, -0.1f, 0.f};
    H ads(write_dataset(sent.id, "audio", H5T_NATIVE_FLOAT, {4}, audio), H5Dclose);
  }
  H tpls(H5Gcreate2(file.id, "templates", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  H tds(write_dataset(tpls.id, "s", H5T_NATIVE_FLOAT, {1, 3}, verts), H5Dclose);
  H regions(H5Gcreate2(file.id, "regions", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  const int32_t lips[1] = {0};
  H rds(write_dataset(regions.id, "lips", H5T_NATIVE_INT32, {1}, lips), H5Dclose);

  const hid_t places[] = {file.id, sent.id, regions.id, rds.id, vds.id, tds.id};
  const char* names[] = {"format", "format_version", "fps", "sample_rate", "lip_pair", "source",
                         "original_size", "creator", "layout"};
  const int count = in.ConsumeIntegralInRange<int>(0, 16);
  for (int i = 0; i < count && in.remaining_bytes() > 0; ++i) {
    const hid_t loc = places[in.ConsumeIntegralInRange<int>(0, 5)];
    const int pick = in.ConsumeIntegralInRange<int>(0, 9);
    std::string name = pick < 9 ? names[pick] : in.ConsumeRandomLengthString(24);
    if (name.empty() || name.find('\0') != std::string::npos || name == ".") continue;
    write_attribute(in, loc, name);
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  static const bool silenced = [] {
    H5open();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)silenced;
  FuzzedDataProvider in(data, size);
  const std::string path = (fuzz::scratch_dir() / "fuzz.h5").string();
  if (!build_store(in, path)) return 0;
  (void)io::is_store(path);
  fuzz::expect_errors_naming(path, [&] {
    nlohmann::json j = io::h5_summary(path);
    (void)j.dump(2);  // as `lipbench inspect --json` prints it
  });
  fuzz::expect_errors_naming(path, [&] { (void)io::read_store(path); });
  fuzz::expect_errors_naming(path, [&] { (void)io::store_sequence_ids(path); });
  fuzz::expect_errors_naming(path, [&] { (void)io::read_store_sequence(path, "s_t"); });
  return 0;
}
