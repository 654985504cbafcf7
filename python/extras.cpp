#include "python/extras.hpp"

#include <pybind11/numpy.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/h5tree.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/pickle.hpp"
#include "io/safetensors.hpp"
#include "python/arrays.hpp"
#include "python/keywords.hpp"
#include "pipeline/run_inputs.hpp"
#include "runner/imitator.hpp"
#include "runner/model.hpp"

namespace lipbench::python {
namespace {

/// A float vector handed to numpy without a copy: the array owns it through a capsule.
py::array_t<float> float_array(std::vector<float>&& v, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<float>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<float>*>(p); });
  return py::array_t<float>(shape, owned->data(), free_it);
}

std::string fspath(const py::object& o) { return py::str(py::module_::import("os").attr("fspath")(o)).cast<std::string>(); }

// ---- audio and template arguments (Imitator.predict, Model.predict) ---------------------------
/// Mono samples from a file path (its own rate) or a 1-D array (at `sample_rate`); `source` names it.
std::vector<float> audio_argument(const py::object& audio, int& sample_rate, std::string& source) {
  std::vector<float> x;
  source = "audio";
  if (py::isinstance<py::str>(audio) || py::hasattr(audio, "__fspath__")) {
    source = fspath(audio);
    io::Audio au = io::read_audio(source);
    x = std::move(au.samples);
    sample_rate = au.sample_rate;
  } else {
    auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(audio);
    if (!a) throw InputError("audio", "expected a 1-D float array of samples or a file path");
    if (a.ndim() != 1) throw InputError("audio", "expected a 1-D array of mono samples, got " + std::to_string(a.ndim()) + " dimensions");
    x.assign(a.data(), a.data() + a.size());
    for (float v : x)
      if (!std::isfinite(v)) throw InputError("audio", "holds NaN or Inf");
  }
  return x;
}

/// The template (vd floats) from a .npy / mesh path or an array.
std::vector<float> template_argument(const py::object& templ, int vd) {
  if (py::isinstance<py::str>(templ) || py::hasattr(templ, "__fspath__")) {
    const std::string p = fspath(templ);
    std::vector<float> t = io::is_mesh_file(p) ? io::read_mesh_positions(p) : io::read_npy(p).to_float();
    if (static_cast<int>(t.size()) != vd)
      throw InputError(p, "template has " + std::to_string(t.size() / 3) + " vertices but the model predicts " + std::to_string(vd / 3));
    return t;
  }
  return template_from(templ, vd / 3, "template").positions;
}

/// `x` at 16 kHz (lipbench's resampler when `sample_rate` differs).
void to_16k(std::vector<float>& x, int sample_rate, const std::string& source) {
  if (sample_rate == 16000) return;
  try {
    x = io::resample_samples(x, sample_rate, 16000);
  } catch (const InputError& e) {
    throw InputError(source, e.what());
  }
}

// ---- Imitator ----------------------------------------------------------------------------------
class Imitator {
 public:
  explicit Imitator(const std::string& path) : m_(std::make_unique<runner::ImitatorModel>(runner::ImitatorModel::load(path))) {}

  /// The same steps as `lipbench run --audio A --template T --condition C` (cli/run.cpp): audio
  /// mono at 16 kHz (resampled with lipbench's resampler when `sample_rate` differs), the one-hot
  /// style of `condition`, features, motion decoder, template added.
  py::array_t<float> predict(py::object audio, py::object templ, int condition, int sample_rate) {
    const int vd = m_->config().vertice_dim;
    const int classes = m_->config().num_identity_classes;
    if (condition < 0 || condition >= classes)
      throw InputError("condition", std::to_string(condition) + " is outside the model's " + std::to_string(classes) +
                                        " identity classes (0.." + std::to_string(classes - 1) + ")");
    std::string source;
    std::vector<float> x = audio_argument(audio, sample_rate, source);
    std::vector<float> t = template_argument(templ, vd);
    std::vector<float> out = run_released([&] {
      to_16k(x, sample_rate, source);
      if (m_->output_frames(x.size()) < 1) throw InputError(source, "audio is too short for one output frame");
      std::vector<float> w(static_cast<size_t>(classes), 0.0f);
      w[static_cast<size_t>(condition)] = 1.0f;
      const runner::MotionDecoder& md = m_->motion();
      std::vector<float> style = md.style_for_weights(w);
      return md.vertices(m_->viseme_features(x.data(), x.size(), nullptr, style.data()), style.data(), t.data());
    });
    const auto T = static_cast<py::ssize_t>(out.size() / static_cast<size_t>(vd));
    return float_array(std::move(out), {T, vd});
  }

  py::object config() const { return to_python(nlohmann::json::parse(m_->config().to_json())); }
  std::string path() const { return m_->path(); }

 private:
  std::unique_ptr<runner::ImitatorModel> m_;
};

// ---- Model: any family through runner::load_model ----------------------------------------------
class Model {
 public:
  Model(const std::string& path, const runner::LoadOptions& o) : m_(runner::load_model(path, o)) {}

  /// The same steps as `lipbench run --audio A --template T --condition C` (pipeline/run): audio mono
  /// at 16 kHz, the one-hot of `condition` (an index, or a training subject's name), the family's
  /// predict(), the template added.
  py::array_t<float> predict(py::object audio, py::object templ, py::object condition, int sample_rate) {
    const int vd = m_->vertice_dim();
    std::string cond;
    if (py::isinstance<py::bool_>(condition)) throw InputError("condition", "expected an index or a subject's name, not a bool");
    if (py::isinstance<py::int_>(condition)) {
      const long long c = condition.cast<long long>();
      if (c < 0 || c >= m_->num_conditions())
        throw InputError("condition", std::to_string(c) + " is outside the model's " + std::to_string(m_->num_conditions()) +
                                          " conditions (0.." + std::to_string(m_->num_conditions() - 1) + ")");
      cond = std::to_string(c);
    } else if (py::isinstance<py::str>(condition)) {
      cond = condition.cast<std::string>();
    } else {
      throw InputError("condition", "expected an index or a training subject's name");
    }
    int index = 0;
    try {
      index = pipeline::resolve_condition(cond, m_->num_conditions(), m_->train_subjects()).index;
    } catch (const InputError& e) {
      // The known splits are named after the command that makes them ("lipbench synth --preset
      // mini's"); a Python message names no command-line flag.
      std::string r = e.reason();
      for (size_t at; (at = r.find("synth --preset ")) != std::string::npos;) r.replace(at, 15, "synth preset ");
      throw InputError(e.file(), r);
    }
    std::string source;
    std::vector<float> x = audio_argument(audio, sample_rate, source);
    std::vector<float> t = template_argument(templ, vd);
    std::vector<float> out = run_released([&] {
      to_16k(x, sample_rate, source);
      if (m_->output_frames(x.size()) < 1) throw InputError(source, "audio is too short for one output frame");
      return m_->predict(x.data(), x.size(), t.data(), index);
    });
    const auto T = static_cast<py::ssize_t>(out.size() / static_cast<size_t>(vd));
    return float_array(std::move(out), {T, vd});
  }
  const runner::Model& model() const { return *m_; }

 private:
  std::unique_ptr<runner::Model> m_;
};

// ---- read ----------------------------------------------------------------------------------------
py::array ndarray(const io::NdArray& a) {
  std::vector<py::ssize_t> shape(a.shape.begin(), a.shape.end());
  py::dtype dt(a.dtype.descr());
  if (a.fortran_order) {  // a C-order array of the reversed shape, transposed: the same F-order array
    std::vector<py::ssize_t> rev(shape.rbegin(), shape.rend());
    py::array c(dt, rev);
    if (static_cast<size_t>(c.nbytes()) != a.nbytes) throw FormatError(a.source, "array data does not match its shape");
    std::memcpy(c.mutable_data(), a.bytes, a.nbytes);
    return c.attr("T");
  }
  py::array c(dt, shape);
  if (static_cast<size_t>(c.nbytes()) != a.nbytes) throw FormatError(a.source, "array data does not match its shape");
  std::memcpy(c.mutable_data(), a.bytes, a.nbytes);
  return c;
}

py::object pyvalue(const io::PyValue& v) {
  if (v.is_none()) return py::none();
  if (v.is_bool()) return py::bool_(v.as_bool());
  if (v.is_int()) return py::int_(v.as_int());
  if (v.is_float()) return py::float_(v.as_float());
  if (v.is_str()) return py::str(v.as_str());
  if (v.is_bytes()) return py::bytes(v.as_bytes());
  if (v.is_array()) return ndarray(v.as_array());
  if (v.is_list()) {
    py::list l;
    for (const auto& e : v.as_list()) l.append(pyvalue(e));
    return l;
  }
  if (v.is_tuple()) {
    py::list l;
    for (const auto& e : v.as_tuple()) l.append(pyvalue(e));
    return py::tuple(l);
  }
  py::dict d;
  for (const auto& [k, e] : v.as_dict()) d[pyvalue(k)] = pyvalue(e);
  return d;
}

py::object safetensors(const std::string& path) {
  io::SafeTensors st = io::SafeTensors::open(path);
  py::dict d;
  static const std::map<std::string, std::string> kDescr = {{"F32", "<f4"}, {"F64", "<f8"}, {"F16", "<f2"}, {"I64", "<i8"},
                                                            {"I32", "<i4"}, {"I16", "<i2"}, {"I8", "|i1"},  {"U8", "|u1"},
                                                            {"BOOL", "|b1"}};
  for (const auto& [name, t] : st.tensors()) {
    std::vector<py::ssize_t> shape(t.shape.begin(), t.shape.end());
    auto it = kDescr.find(t.dtype);
    if (it == kDescr.end()) {  // BF16: no numpy dtype; widened exactly to float32
      d[py::str(name)] = float_array(t.to_float(), shape);
      continue;
    }
    py::array a(py::dtype(it->second), shape);
    if (static_cast<size_t>(a.nbytes()) != t.nbytes) throw FormatError(path, "tensor '" + name + "' does not match its shape");
    std::memcpy(a.mutable_data(), t.data, t.nbytes);
    d[py::str(name)] = a;
  }
  return d;
}

// ---- read: HDF5 -----------------------------------------------------------------------------------
py::object decoded(const std::string& s) {
  PyObject* o = PyUnicode_DecodeUTF8(s.data(), static_cast<Py_ssize_t>(s.size()), "replace");
  if (!o) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(o);
}

/// Strings of `shape` from `strings` (C order) as nested lists; a scalar as one str.
py::object string_list(const std::vector<std::string>& strings, const std::vector<int64_t>& shape, size_t dim, size_t& at) {
  if (dim == shape.size()) return decoded(strings[at++]);
  py::list l;
  for (int64_t i = 0; i < shape[dim]; ++i) l.append(string_list(strings, shape, dim + 1, at));
  return l;
}

py::object h5value(const io::H5Value& v) {
  switch (v.kind) {
    case io::H5Value::Kind::kEmpty: return py::none();
    case io::H5Value::Kind::kStrings: {
      size_t at = 0;
      return string_list(v.strings, v.shape, 0, at);
    }
    case io::H5Value::Kind::kArray: break;
  }
  py::array a = ndarray(v.array);
  if (v.array.shape.empty()) return a[py::tuple()];  // a scalar: the numpy scalar, as h5py's ds[()]
  return a;
}

py::dict h5attrs(const std::map<std::string, io::H5Value>& attrs) {
  py::dict d;
  for (const auto& [k, v] : attrs) d[decoded(k)] = h5value(v);
  return d;
}

py::object h5node(const io::H5Node& n, const py::object& group_cls) {
  if (n.kind == io::H5Node::Kind::kDataset) return h5value(n.value);
  py::object g = group_cls();
  py::dict dataset_attrs;
  for (const auto& [name, m] : n.members) {
    g[decoded(name)] = h5node(m, group_cls);
    if (m.kind == io::H5Node::Kind::kDataset && !m.attributes.empty()) dataset_attrs[decoded(name)] = h5attrs(m.attributes);
  }
  g.attr("attrs") = h5attrs(n.attributes);
  g.attr("dataset_attrs") = dataset_attrs;
  return g;
}

py::object read_h5(const std::string& path) {
  py::object group_cls = py::module_::import("lipbench").attr("Group");
  io::H5Node root = run_released([&] { return io::read_h5_tree(path); });
  return h5node(root, group_cls);
}

py::object read(py::object path_obj) {
  const std::string path = fspath(path_obj);
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (!std::filesystem::exists(path)) throw NotFoundError(path, "no such file");
  if (ext == ".npy") return ndarray(io::read_npy(path));
  if (ext == ".npz") {
    py::dict d;
    for (const auto& [k, a] : io::read_npz(path)) d[py::str(k)] = ndarray(a);
    return d;
  }
  if (ext == ".pkl" || ext == ".pickle") return pyvalue(io::read_pickle(path));
  if (ext == ".safetensors") return safetensors(path);
  if (ext == ".h5" || ext == ".hdf5" || ext == ".hdf") return read_h5(path);
  if (io::is_mesh_file(path)) {
    io::Mesh mesh = io::read_mesh(path);
    const auto V = static_cast<py::ssize_t>(mesh.vertices());
    const auto F = static_cast<py::ssize_t>(mesh.faces.size());
    py::array_t<int32_t> faces({F, py::ssize_t{3}});
    if (F) std::memcpy(faces.mutable_data(), mesh.faces.data(), mesh.faces.size() * sizeof(mesh.faces[0]));
    py::dict d;
    d["vertices"] = float_array(std::move(mesh.positions), {V, 3});
    d["faces"] = faces;
    return d;
  }
  if (ext == ".wav" || ext == ".flac" || ext == ".ogg") {
    io::Audio au = io::read_audio(path);
    const auto n = static_cast<py::ssize_t>(au.samples.size());
    py::dict d;
    d["samples"] = float_array(std::move(au.samples), {n});
    d["sample_rate"] = au.sample_rate;
    return d;
  }
  throw UnsupportedFormatError(path, "unknown file type '" + ext + "' (read takes .npy, .npz, .pkl, .h5/.hdf5, .safetensors, .obj/.ply meshes, .wav/.flac/.ogg)");
}

}  // namespace

void bind_imitator(py::module_& m) {
  py::class_<Imitator>(m, "Imitator")
      .def(py::init([](py::object path) {
             return in_call(Call::kImitator, [&] { return std::make_unique<Imitator>(fspath(path)); });
           }),
           py::arg("path"))
      .def(
          "predict",
          [](Imitator& self, py::object audio, py::object templ, int condition, int sample_rate) {
            return in_call(Call::kImitator,
                           [&] { return self.predict(std::move(audio), std::move(templ), condition, sample_rate); });
          },
          py::arg("audio"), py::arg("template"), py::kw_only(), py::arg("condition") = 2, py::arg("sample_rate") = 16000)
      .def_property_readonly("config", &Imitator::config)
      .def_property_readonly("path", &Imitator::path);
}

namespace {
py::list string_list(const std::vector<std::string>& v) {
  py::list l;
  for (const std::string& x : v) l.append(py::str(x));
  return l;
}
}  // namespace

void bind_model(py::module_& m) {
  auto text = [](const py::object& o, const char* name) -> std::string {
    if (o.is_none()) return "";
    if (py::isinstance<py::str>(o)) return o.cast<std::string>();
    if (py::hasattr(o, "__fspath__")) return fspath(o);
    throw InputError(name, "expected a string");
  };
  py::class_<Model>(m, "Model")
      .def(py::init([text](py::object path, py::object arch, py::object dataset, py::object vqvae, py::object config) {
             return in_call(Call::kModel, [&] {
               runner::LoadOptions o;
               o.arch = text(arch, "arch");
               o.dataset = text(dataset, "dataset");
               o.vqvae = text(vqvae, "vqvae");
               if (py::isinstance<py::list>(config) || py::isinstance<py::tuple>(config)) {
                 for (const py::handle& h : config) o.config += (o.config.empty() ? "" : ",") + text(py::reinterpret_borrow<py::object>(h), "config");
               } else {
                 o.config = text(config, "config");
               }
               return std::make_unique<Model>(fspath(path), o);
             });
           }),
           py::arg("path"), py::kw_only(), py::arg("arch") = py::none(), py::arg("dataset") = py::none(),
           py::arg("vqvae") = py::none(), py::arg("config") = py::none())
      .def(
          "predict",
          [](Model& self, py::object audio, py::object templ, py::object condition, int sample_rate) {
            return in_call(Call::kModel,
                           [&] { return self.predict(std::move(audio), std::move(templ), std::move(condition), sample_rate); });
          },
          py::arg("audio"), py::arg("template"), py::kw_only(), py::arg("condition") = 2, py::arg("sample_rate") = 16000)
      .def_property_readonly("arch", [](const Model& s) { return s.model().arch(); })
      .def_property_readonly("dataset", [](const Model& s) { return s.model().dataset(); })
      .def_property_readonly("fps", [](const Model& s) { return s.model().fps(); })
      .def_property_readonly("vertice_dim", [](const Model& s) { return s.model().vertice_dim(); })
      .def_property_readonly("num_conditions", [](const Model& s) { return s.model().num_conditions(); })
      .def_property_readonly("train_subjects", [](const Model& s) { return string_list(s.model().train_subjects()); })
      .def_property_readonly("files", [](const Model& s) { return string_list(s.model().files()); })
      .def("output_frames", [](const Model& s, size_t n) { return s.model().output_frames(n); }, py::arg("samples"));
}

void bind_readers(py::module_& m) {
  m.def("read", [](py::object path) { return in_call(Call::kRead, [&] { return read(std::move(path)); }); }, py::arg("path"));
}

}  // namespace lipbench::python
