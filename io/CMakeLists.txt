add_library(lipbench_io
  audio.cpp
  dataset_loader.cpp
  h5file.cpp
  h5store.cpp
  h5summary.cpp
  h5tree.cpp
  json_file.cpp
  mapped_file.cpp
  mead_layout.cpp
  mesh.cpp
  ndarray.cpp
  npy.cpp
  npz.cpp
  flame_model.cpp
  blendshape_basis.cpp
  pickle.cpp
  predictions.cpp
  regions.cpp
  safetensors.cpp
  torch_checkpoint.cpp
  zip_archive.cpp
)
add_library(lipbench::io ALIAS lipbench_io)
target_include_directories(lipbench_io PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(lipbench_io SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(lipbench_io
  PUBLIC lipbench::core nlohmann_json::nlohmann_json
  PRIVATE OpenMeshCore lipbench::lazy_hdf5 ZLIB::ZLIB lipbench::lazy_sndfile lipbench::lazy_samplerate)
target_compile_definitions(lipbench_io PRIVATE ${HDF5_DEFINITIONS} _USE_MATH_DEFINES)
lipbench_warnings(lipbench_io)
