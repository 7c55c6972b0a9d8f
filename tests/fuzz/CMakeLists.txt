# libFuzzer targets, one per reader of untrusted bytes (the `fuzz` preset; scripts/fuzz.sh runs
# them). Each links only the libraries it exercises, so the stage builds as little as possible.
if(NOT TRAJPRED_WITH_SERVER)
  message(FATAL_ERROR "TRAJPRED_FUZZ needs TRAJPRED_WITH_SERVER (the request and stream targets)")
endif()

add_custom_target(trajpred_fuzzers)

# The targets parse protobuf messages but never call a gRPC stub: this build's trajpred_proto
# leaves the generated stubs out, which saves about a quarter of the stage's compile time.
file(GLOB_RECURSE protos RELATIVE ${PROJECT_SOURCE_DIR}/proto ${PROJECT_SOURCE_DIR}/proto/*.proto)
foreach(proto ${protos})
  string(REGEX REPLACE "\\.proto$" ".grpc.pb.cc" stub ${proto})
  set_source_files_properties(${PROJECT_BINARY_DIR}/proto/gen/${stub}
    DIRECTORY ${PROJECT_SOURCE_DIR}/proto PROPERTIES HEADER_FILE_ONLY ON)
endforeach()

function(trajpred_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name}_fuzzer ${ARG_SOURCES})
  target_include_directories(${name}_fuzzer PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name}_fuzzer PRIVATE ${ARG_LIBS})
  target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
  trajpred_apply_warnings(${name}_fuzzer)
  add_dependencies(trajpred_fuzzers ${name}_fuzzer)
endfunction()

trajpred_fuzzer(safetensors SOURCES safetensors_fuzzer.cc LIBS trajpred_model)
# The readers, without what is built on them (model/dataset): less to build for the same targets.
trajpred_fuzzer(ngsim SOURCES ngsim_fuzzer.cc LIBS trajpred_tracks)
trajpred_fuzzer(sumo_fcd SOURCES sumo_fcd_fuzzer.cc LIBS trajpred_tracks)
trajpred_fuzzer(dataset SOURCES dataset_fuzzer.cc LIBS trajpred_dataset)
# The checkpoint reader alone: the rest of trajpred_training (the backward passes, the trainer)
# is code this target never calls.
trajpred_fuzzer(checkpoint
  SOURCES checkpoint_fuzzer.cc ${PROJECT_SOURCE_DIR}/model/training/checkpoint.cc
  LIBS trajpred_model)
trajpred_fuzzer(predict SOURCES predict_fuzzer.cc LIBS trajpred_api)
trajpred_fuzzer(stream SOURCES stream_fuzzer.cc LIBS trajpred_stream_core trajpred_api)
trajpred_fuzzer(scene_json SOURCES scene_json_fuzzer.cc LIBS trajpred_client_lib trajpred_api)
trajpred_fuzzer(flagfile SOURCES flagfile_fuzzer.cc LIBS trajpred_util absl::flags absl::time)
