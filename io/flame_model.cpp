#include "io/flame_model.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "core/huge_pages.hpp"
#include "io/ndarray.hpp"
#include "io/npz.hpp"
#include "io/pickle.hpp"

namespace lipbench::io {
namespace {

const char* const kKeys[] = {"f", "v_template", "shapedirs", "posedirs", "J_regressor", "kintree_table", "weights"};

class Reader {
 public:
  Reader(const std::string& path, const PyValue& root) : path_(path), root_(root) {}

  const PyValue& value(const std::string& key) const {
    const PyValue* v = root_.get(key);
    if (v == nullptr)
      throw FormatError(path_, "no key '" + key + "': a FLAME model file holds f, v_template, shapedirs, posedirs, "
                               "J_regressor, kintree_table and weights");
    return *v;
  }

  const NdArray& array(const std::string& key) const {
    const PyValue& v = value(key);
    if (!v.is_array()) throw FormatError(path_, "'" + key + "' is a " + v.kind_name() + ", not an array");
    return v.as_array();
  }

  /// The array `key` with `dims` dimensions (−1: any size), its values as float32.
  std::vector<float> floats(const std::string& key, const std::vector<int64_t>& dims, std::vector<int64_t>& shape) const {
    const NdArray& a = array(key);
    bool ok = a.shape.size() == dims.size();
    for (size_t i = 0; ok && i < dims.size(); ++i) ok = dims[i] < 0 || a.shape[i] == dims[i];
    if (!ok) throw FormatError(path_, "'" + key + "' has shape " + format_shape(a.shape) + ", expected " + want_text(dims));
    if (a.dtype.kind != 'f' && a.dtype.kind != 'i' && a.dtype.kind != 'u')
      throw FormatError(path_, "'" + key + "' has dtype " + a.dtype.descr() + ", not a number type");
    shape = a.shape;
    std::vector<float> out = a.to_float();
    for (size_t i = 0; i < out.size(); ++i)
      if (!std::isfinite(out[i]))
        throw FormatError(path_, "'" + key + "' holds a non-finite value (NaN or Inf) at element " + std::to_string(i));
    return out;
  }

  /// The array `key` of shape (V, 3, K) as float32, direction-major (K × V × 3: each direction's
  /// offsets contiguous, so that the layer adds a direction in one pass): converted and
  /// transposed 16 rows at a time straight from the stored bytes, into memory on huge pages.
  std::vector<float> directions(const std::string& key, int64_t V, int64_t& K) const {
    const NdArray& a = array(key);
    if (a.shape.size() != 3 || a.shape[0] != V || a.shape[1] != 3)
      throw FormatError(path_, "'" + key + "' has shape " + format_shape(a.shape) + ", expected " + want_text({V, 3, -1}));
    if (a.dtype.kind != 'f' && a.dtype.kind != 'i' && a.dtype.kind != 'u')
      throw FormatError(path_, "'" + key + "' has dtype " + a.dtype.descr() + ", not a number type");
    K = a.shape[2];
    const int64_t rows = V * 3;
    if (a.fortran_order || static_cast<int64_t>(a.nbytes) != rows * K * a.dtype.itemsize) {  // rare: the general path
      std::vector<int64_t> s;
      const std::vector<float> f = floats(key, {V, 3, -1}, s);
      std::vector<float> out = huge_vector<float>(f.size());
      for (int64_t r = 0; r < rows; ++r)
        for (int64_t k = 0; k < K; ++k) out[static_cast<size_t>(k * rows + r)] = f[static_cast<size_t>(r * K + k)];
      return out;
    }
    constexpr int64_t kRows = 16;
    std::vector<float> out = huge_vector<float>(static_cast<size_t>(rows * K));
    std::vector<float> block(static_cast<size_t>(kRows * K));
    for (int64_t r0 = 0; r0 < rows; r0 += kRows) {
      const int64_t nr = std::min(kRows, rows - r0);
      convert_elements(a.dtype, a.bytes + static_cast<size_t>(r0 * K * a.dtype.itemsize), static_cast<size_t>(nr * K), block.data());
      for (int64_t i = 0; i < nr * K; ++i)
        if (!std::isfinite(block[static_cast<size_t>(i)]))
          throw FormatError(path_, "'" + key + "' holds a non-finite value (NaN or Inf) at element " + std::to_string(r0 * K + i));
      for (int64_t k = 0; k < K; ++k) {
        float* dst = out.data() + static_cast<size_t>(k * rows + r0);
        for (int64_t r = 0; r < nr; ++r) dst[r] = block[static_cast<size_t>(r * K + k)];
      }
    }
    return out;
  }

  static std::string want_text(const std::vector<int64_t>& dims) {
    std::string out = "(";
    for (size_t i = 0; i < dims.size(); ++i) out += (i ? ", " : "") + (dims[i] < 0 ? std::string("N") : std::to_string(dims[i]));
    return out + ")";
  }

  /// J_regressor: a dense array or a scipy csc/csr matrix (its pickled state), as J × V floats.
  std::vector<float> regressor(int64_t V, int64_t& J, FlameModel& m) const {
    const PyValue& v = value("J_regressor");
    if (v.is_array()) {
      std::vector<int64_t> shape;
      std::vector<float> d = floats("J_regressor", {-1, V}, shape);
      J = shape[0];
      m.j_regressor_storage = "dense";
      m.j_regressor_nonzeros = static_cast<int64_t>(std::count_if(d.begin(), d.end(), [](float x) { return x != 0.0f; }));
      return d;
    }
    if (!v.is_object()) throw FormatError(path_, "'J_regressor' is a " + v.kind_name() + ", not an array or a sparse matrix");
    const OpaqueObject& o = v.as_object();
    const bool csc = o.cls.size() >= 10 && o.cls.compare(o.cls.size() - 10, 10, "csc_matrix") == 0;
    const bool csr = o.cls.size() >= 10 && o.cls.compare(o.cls.size() - 10, 10, "csr_matrix") == 0;
    if ((!csc && !csr) || !o.state.is_dict())
      throw FormatError(path_, "'J_regressor' is a '" + o.cls + "' object, not an array or a scipy csc/csr matrix");
    const PyValue* shp = o.state.get("_shape");
    if (shp == nullptr) shp = o.state.get("shape");
    const PyValue* data = o.state.get("data");
    const PyValue* indices = o.state.get("indices");
    const PyValue* indptr = o.state.get("indptr");
    if (!shp || !shp->is_tuple() || shp->as_tuple().size() != 2 || !data || !data->is_array() || !indices ||
        !indices->is_array() || !indptr || !indptr->is_array())
      throw FormatError(path_, "'J_regressor' (" + o.cls + ") lacks its shape, data, indices or indptr");
    const int64_t rows = shp->as_tuple()[0].as_int(), cols = shp->as_tuple()[1].as_int();
    if (cols != V || rows < 1 || rows > 64)
      throw FormatError(path_, "'J_regressor' has shape (" + std::to_string(rows) + ", " + std::to_string(cols) +
                                   "), expected (J, " + std::to_string(V) + ") with 1 <= J <= 64");
    const std::vector<double> x = data->as_array().to_double();
    const std::vector<int64_t> idx = indices->as_array().to_int64();
    const std::vector<int64_t> ptr = indptr->as_array().to_int64();
    const int64_t outer = csc ? cols : rows, inner = csc ? rows : cols;
    if (static_cast<int64_t>(ptr.size()) != outer + 1 || idx.size() != x.size() || ptr.front() != 0 ||
        ptr.back() != static_cast<int64_t>(x.size()))
      throw FormatError(path_, "'J_regressor' (" + o.cls + "): indptr, indices and data do not fit its shape");
    std::vector<float> d(static_cast<size_t>(rows * cols), 0.0f);
    for (int64_t c = 0; c < outer; ++c) {
      if (ptr[static_cast<size_t>(c)] > ptr[static_cast<size_t>(c) + 1])
        throw FormatError(path_, "'J_regressor' (" + o.cls + "): indptr decreases at " + std::to_string(c));
      for (int64_t k = ptr[static_cast<size_t>(c)]; k < ptr[static_cast<size_t>(c) + 1]; ++k) {
        const int64_t r = idx[static_cast<size_t>(k)];
        if (r < 0 || r >= inner)
          throw FormatError(path_, "'J_regressor' (" + o.cls + "): index " + std::to_string(r) + " is outside [0, " +
                                       std::to_string(inner) + ")");
        const double val = x[static_cast<size_t>(k)];
        if (!std::isfinite(val)) throw FormatError(path_, "'J_regressor' holds a non-finite value");
        const int64_t row = csc ? r : c, col = csc ? c : r;
        // scipy sums duplicate entries (todense); so does this, in float64, rounded at the end
        d[static_cast<size_t>(row * cols + col)] =
            static_cast<float>(static_cast<double>(d[static_cast<size_t>(row * cols + col)]) + val);
      }
    }
    J = rows;
    m.j_regressor_storage = csc ? "csc" : "csr";
    m.j_regressor_nonzeros = static_cast<int64_t>(x.size());
    return d;
  }

 private:
  const std::string& path_;
  const PyValue& root_;
};

}  // namespace

bool looks_like_flame_model(const std::vector<std::string>& keys) {
  for (const char* k : kKeys)
    if (std::find(keys.begin(), keys.end(), k) == keys.end()) return false;
  return true;
}

FlameModel read_flame_model(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw NotFoundError(path, "no such FLAME model file");
  if (std::filesystem::path(path).extension() == ".npz") {  // the same keys as arrays (np.savez), J_regressor dense
    PyValue::Dict d;
    for (auto& [k, a] : read_npz(path)) d.emplace_back(PyValue(k), PyValue(std::move(a)));
    return flame_model_from_pickle(PyValue::dict(std::move(d)), path);
  }
  return flame_model_from_pickle(read_pickle(path), path);
}

FlameModel flame_model_from_pickle(const PyValue& root, const std::string& path) {
  if (!root.is_dict()) throw FormatError(path, "holds a " + root.kind_name() + ", not the dict of a FLAME model file");
  Reader r(path, root);
  FlameModel m;
  m.source = path;
  std::vector<int64_t> s;
  m.v_template = r.floats("v_template", {-1, 3}, s);
  const int64_t V = s[0];
  if (V < 3) throw FormatError(path, "'v_template' has " + std::to_string(V) + " vertices");
  m.vertices = V;
  m.shapedirs = r.directions("shapedirs", V, m.shape_dirs);
  m.posedirs = r.directions("posedirs", V, m.pose_dirs);
  int64_t J = 0;
  m.j_regressor = r.regressor(V, J, m);
  m.joints = J;
  if (m.pose_dirs != 9 * (J - 1))
    throw FormatError(path, "'posedirs' has " + std::to_string(m.pose_dirs) + " directions, expected 9 x (J - 1) = " +
                                std::to_string(9 * (J - 1)) + " for the " + std::to_string(J) + " joints of J_regressor");
  m.weights = r.floats("weights", {V, J}, s);
  const NdArray& kt = r.array("kintree_table");
  if (kt.shape.size() != 2 || kt.shape[0] != 2 || kt.shape[1] != J)
    throw FormatError(path, "'kintree_table' has shape " + format_shape(kt.shape) + ", expected (2, " + std::to_string(J) + ")");
  const std::vector<int64_t> tree = kt.to_int64();
  m.parents.assign(static_cast<size_t>(J), -1);
  for (int64_t j = 1; j < J; ++j) {
    const int64_t p = tree[static_cast<size_t>(j)];
    if (p < 0 || p >= j)
      throw FormatError(path, "'kintree_table': the parent " + std::to_string(p) + " of joint " + std::to_string(j) +
                                  " does not precede it (FLAME's tree: 0 root, 1 neck, 2 jaw, 3-4 eyes)");
    m.parents[static_cast<size_t>(j)] = static_cast<int32_t>(p);
  }
  const NdArray& f = r.array("f");
  if (f.shape.size() != 2 || f.shape[1] != 3 || (f.dtype.kind != 'i' && f.dtype.kind != 'u'))
    throw FormatError(path, "'f' has shape " + format_shape(f.shape) + " and dtype " + f.dtype.descr() +
                                ", expected (F, 3) integers");
  const std::vector<int64_t> fi = f.to_int64();
  m.faces.resize(static_cast<size_t>(f.shape[0]));
  for (size_t i = 0; i < fi.size(); ++i) {
    if (fi[i] < 0 || fi[i] >= V)
      throw FormatError(path, "'f': face " + std::to_string(i / 3) + " uses vertex " + std::to_string(fi[i]) +
                                  ", outside [0, " + std::to_string(V) + ")");
    m.faces[i / 3][i % 3] = static_cast<int32_t>(fi[i]);
  }
  return m;
}

}  // namespace lipbench::io
