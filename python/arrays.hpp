#pragma once
/// \file arrays.hpp
/// Python objects → lipbench's views, for the bindings in module.cpp. Held with the GIL; the
/// returned views stay valid while the HeldVertices (which keeps the numpy array alive) lives, so
/// the work on them can run with the GIL released.
///
///   HeldVertices gt = held_vertices(obj, "gt");        // (T, V·3) or (T, V, 3), float32/float64
///   py::gil_scoped_release nogil;                      // gt.view is plain memory from here on
///   use(gt.view);                                      // T×V×3 floats, metres
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/atomic_file.hpp"
#include "core/dataset_model.hpp"
#include "core/signals.hpp"
#include "core/vertex_array.hpp"

namespace lipbench::python {
namespace py = pybind11;

/// A vertex sequence borrowed from (or, when it had to be converted, copied out of) a Python object.
struct HeldVertices {
  py::array array;   ///< the float32 C-contiguous array `view` points into
  VertexArray view;  ///< T×V×3 floats, frames outermost
  bool copied = false;  ///< true when the input was not a contiguous native float32 array
};

/// Accepts a numpy array, anything with __array__ (a CPU torch tensor) or the buffer protocol.
/// Shape (T, V·3) or (T, V, 3), T ≥ 1; dtype float32 (borrowed when C-contiguous and aligned) or
/// float64 (converted). \throw InputError(name, reason) for anything else
HeldVertices held_vertices(py::handle obj, const std::string& name);

/// A V×3 template from (V, 3) or (V·3,) floats (positions_f64 keeps float64 input unrounded).
/// \throw InputError(name, ...) for another shape, a V other than `vertices`, or NaN/Inf
Template template_from(py::handle obj, int64_t vertices, const std::string& name);

/// Integer indices of a region (any integer array-like, 1-D). \throw InputError(name, ...)
std::vector<int64_t> index_list(py::handle obj, const std::string& name);

/// For its lifetime SIGINT sets lipbench's interrupt flag (core/signals.hpp) instead of
/// Python's: while a call runs without the GIL, Python's handler only notes the signal for the
/// interpreter, which does not look until the call returns. lipbench's loops check the flag
/// (between sequences, decoder steps, stages) and throw Interrupted, which the module turns into
/// KeyboardInterrupt. Nested and concurrent guards share one installation; a process that
/// ignores SIGINT (or has no handler) keeps that.
class Interruptible {
 public:
  Interruptible();
  ~Interruptible();
  Interruptible(const Interruptible&) = delete;
  Interruptible& operator=(const Interruptible&) = delete;
};

/// Runs f() without the GIL under an Interruptible. A signal that arrived after the last check
/// still interrupts: the result is dropped and KeyboardInterrupt raised, as Python would.
template <class F>
auto run_released(F&& f) {
  Interruptible guard;
  auto result = [&] {
    py::gil_scoped_release nogil;
    return f();
  }();
  check_interrupted();
  return result;
}

/// nlohmann::json → dict / list / str / int / float / bool / None.
py::object to_python(const nlohmann::json& j);

}  // namespace lipbench::python
