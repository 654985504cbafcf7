#pragma once
/// \file dataset.hpp
/// Transitional: the dataset loaders are io/dataset_loader.hpp. Kept only for the files of
/// parallel work (cli/run.cpp, pipeline/run_inputs.cpp) until they include the new name; remove
/// it then (nothing else includes it).
#include "io/dataset_loader.hpp"
