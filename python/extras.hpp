#pragma once
/// \file extras.hpp
/// The parts of the Python module beyond scoring: `lipbench.Imitator` (runner/imitator.hpp) and
/// `lipbench.read` (the io/ readers). Each registers its functions on the extension module.
#include <pybind11/pybind11.h>

namespace lipbench::python {
/// Imitator(path): .predict(audio, template, condition=2, sample_rate=16000) → (T, V·3) float32; .config
void bind_imitator(pybind11::module_& m);
/// lipbench.Model(path, arch=, dataset=, vqvae=, config=): any family (runner::load_model).
void bind_model(pybind11::module_& m);
/// read(path) → numpy arrays / dicts for npy, npz, pkl, HDF5 (lipbench.Group trees), safetensors, meshes and audio
void bind_readers(pybind11::module_& m);
}  // namespace lipbench::python
