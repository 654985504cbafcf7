add_library(lipbench_preprocess
  output_folder.cpp
  synth.cpp
  synth_biwi.cpp
  biwi_layout.cpp
  synth_face.cpp
  synth_motion.cpp
  synth_speech.cpp
  sentences.cpp
  resample.cpp
  faceformer_layout.cpp
  pack.cpp
  references.cpp
  flame.cpp
  flame_kernels.cpp
  mead_layout.cpp
)
add_library(lipbench::preprocess ALIAS lipbench_preprocess)
target_include_directories(lipbench_preprocess PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_preprocess PUBLIC lipbench::core lipbench::io nlohmann_json::nlohmann_json
  PRIVATE lipbench::lazy_espeak Threads::Threads)
lipbench_warnings(lipbench_preprocess)
# The FLAME kernels' vector paths must compute the plain loops' bits: no contraction into FMA.
set_source_files_properties(flame_kernels.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
