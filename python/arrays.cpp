#include "python/arrays.hpp"

#include <cmath>
#include <csignal>
#include <mutex>

#include "core/error.hpp"
#include "core/signals.hpp"
#include "io/ndarray.hpp"

namespace lipbench::python {
namespace {

// numpy's NPY_ARRAY_ALIGNED: a misaligned view (from a byte buffer at an odd offset) is copied.
constexpr int kAligned = 0x0100;

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// np.asarray(obj) for anything that is not already an ndarray; the reason numpy (or torch)
/// gives is kept, e.g. "Can't call numpy() on Tensor that requires grad".
py::array as_array(py::handle obj, const std::string& name) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  if (obj.is_none()) throw InputError(name, "is None; expected an array");
  try {
    static py::object asarray = py::module_::import("numpy").attr("asarray");
    return asarray(obj);
  } catch (py::error_already_set& e) {
    std::string why = e.what();
    if (auto nl = why.find('\n'); nl != std::string::npos) why.resize(nl);
    throw InputError(name, "cannot be read as an array (" + why + ")");
  }
}

}  // namespace


namespace {
std::mutex g_sig_mutex;
int g_sig_depth = 0;
struct sigaction g_sig_saved {};
bool g_sig_installed = false;
extern "C" void on_sigint(int) { request_interrupt(); }
}  // namespace

Interruptible::Interruptible() {
  std::lock_guard<std::mutex> lock(g_sig_mutex);
  if (g_sig_depth++ > 0) return;
  struct sigaction old {};
  sigaction(SIGINT, nullptr, &old);
  if (old.sa_handler == SIG_IGN || old.sa_handler == SIG_DFL) return;
  struct sigaction sa {};
  sa.sa_handler = on_sigint;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &g_sig_saved);
  g_sig_installed = true;
}

Interruptible::~Interruptible() {
  std::lock_guard<std::mutex> lock(g_sig_mutex);
  if (--g_sig_depth > 0) return;
  if (g_sig_installed) sigaction(SIGINT, &g_sig_saved, nullptr);
  g_sig_installed = false;
}

HeldVertices held_vertices(py::handle obj, const std::string& name) {
  HeldVertices h;
  py::array a = as_array(obj, name);
  const char kind = a.dtype().kind();
  if (kind != 'f' || (a.itemsize() != 4 && a.itemsize() != 8))
    throw InputError(name, "has dtype " + py::str(a.dtype()).cast<std::string>() + "; expected float32 or float64");
  int64_t T = 0, V = 0;
  if (a.ndim() == 3 && a.shape(2) == 3) {
    T = a.shape(0);
    V = a.shape(1);
  } else if (a.ndim() == 2 && a.shape(1) % 3 == 0) {
    T = a.shape(0);
    V = a.shape(1) / 3;
  } else {
    throw InputError(name, "has shape " + shape_text(a) + "; expected (T, V*3) or (T, V, 3)");
  }
  if (T < 1 || V < 1) throw InputError(name, "has shape " + shape_text(a) + "; it holds no frames");
  const bool borrow = py::array_t<float>::check_(a) && (a.flags() & py::array::c_style) && (a.flags() & kAligned);
  if (borrow) {
    h.array = a;
  } else {
    h.array = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!h.array) throw py::error_already_set();
    h.copied = true;
  }
  h.view.data = static_cast<const float*>(h.array.data());
  h.view.frames = T;
  h.view.vertices = V;
  h.view.frame_stride = V * 3;
  return h;
}

Template template_from(py::handle obj, int64_t vertices, const std::string& name) {
  py::array a = as_array(obj, name);
  if (a.dtype().kind() != 'f') throw InputError(name, "has dtype " + py::str(a.dtype()).cast<std::string>() + "; expected floats");
  const bool ok = (a.ndim() == 2 && a.shape(1) == 3) || (a.ndim() == 1 && a.shape(0) % 3 == 0);
  if (!ok) throw InputError(name, "has shape " + shape_text(a) + "; expected (V, 3) or (V*3,)");
  auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!d) throw py::error_already_set();
  const auto n = static_cast<size_t>(d.size());
  if (static_cast<int64_t>(n / 3) != vertices)
    throw InputError(name, "has " + std::to_string(n / 3) + " vertices; the sequences have " + std::to_string(vertices));
  Template t;
  t.subject = name;
  t.vertices = vertices;
  t.positions_f64.assign(d.data(), d.data() + n);
  for (double v : t.positions_f64)
    if (!std::isfinite(v)) throw InputError(name, "holds NaN or Inf");
  t.positions.assign(t.positions_f64.begin(), t.positions_f64.end());
  // float32 input widens exactly, so positions_f64 is then the file-equivalent of the CLI's.
  return t;
}

std::vector<int64_t> index_list(py::handle obj, const std::string& name) {
  py::array a = as_array(obj, name);
  if (a.dtype().kind() != 'i' && a.dtype().kind() != 'u')
    throw InputError(name, "has dtype " + py::str(a.dtype()).cast<std::string>() + "; expected integer indices");
  if (a.ndim() != 1) throw InputError(name, "has shape " + shape_text(a) + "; expected a 1-D index array");
  auto d = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!d) throw py::error_already_set();
  return std::vector<int64_t>(d.data(), d.data() + d.size());
}

py::object to_python(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::object: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return d;
    }
    case nlohmann::json::value_t::array: {
      py::list l(j.size());
      size_t i = 0;
      for (const auto& v : j) l[i++] = to_python(v);
      return l;
    }
    case nlohmann::json::value_t::string: return py::str(j.get_ref<const std::string&>());
    case nlohmann::json::value_t::boolean: return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer: return py::int_(j.get<int64_t>());
    case nlohmann::json::value_t::number_unsigned: return py::int_(j.get<uint64_t>());
    case nlohmann::json::value_t::number_float: return py::float_(j.get<double>());
    default: return py::none();
  }
}

}  // namespace lipbench::python
