# The model core: layers, architectures, weights I/O. Depends on nothing of the server.
add_library(trajpred_model
  core/architecture.cc
  core/constant_velocity.cc
  core/layer_predictor.cc
  core/neural_predictor.cc
  core/predictor.cc
  core/trained_range.cc
  core/model_params.cc
  kernels/isa.cc
  kernels/packed_model.cc
  kernels/forward_baseline.cc
  kernels/forward_avx2.cc
  kernels/forward_avx512.cc
  kernels/forward_avx512bf16.cc
  weights/safetensors.cc
  weights/model_file.cc
  weights/sha256.cc
)
target_include_directories(trajpred_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_model
  PUBLIC trajpred_util Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format absl::span
  PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto)
trajpred_apply_warnings(trajpred_model)
# The AVX2, AVX-512 and AVX-512 bf16 kernels, selected at run time (kernels/isa.h). Only these files get the
# flags, and they share no inline code with the rest (kernels/forward_kernel.inc says why).
set_source_files_properties(kernels/forward_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(kernels/forward_avx512.cc PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx2;-mfma")
set_source_files_properties(kernels/forward_avx512bf16.cc PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512bf16;-mavx2;-mfma")

# Further parts of the core (recorded tracks, scenes, datasets, training) live in their own folders.
foreach(dir dataset scene tracks traffic training)
  add_subdirectory(${dir})
endforeach()
