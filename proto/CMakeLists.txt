# The gRPC API (package trajpred.v1): one library with the generated messages and stubs.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

# Our API, plus the standard grpc.health.v1 messages for clients (Debian ships no C++ stubs).
file(GLOB TRAJPRED_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/trajpred/v1/*.proto
     ${CMAKE_CURRENT_SOURCE_DIR}/grpc/health/v1/*.proto)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${generated_dir})
set(generated_sources)
foreach(proto ${TRAJPRED_PROTOS})
  get_filename_component(stem ${proto} NAME_WE)
  get_filename_component(dir ${proto} DIRECTORY)
  file(RELATIVE_PATH rel_dir ${CMAKE_CURRENT_SOURCE_DIR} ${dir})
  set(out ${generated_dir}/${rel_dir}/${stem})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${generated_dir}
      --grpc_out=${generated_dir}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${proto}
    COMMENT "protoc ${stem}.proto")
  list(APPEND generated_sources ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()

add_library(trajpred_proto ${generated_sources})
target_include_directories(trajpred_proto SYSTEM PUBLIC ${generated_dir})
target_link_libraries(trajpred_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# The wire codec: validation and the metres/caller-frame <-> ego-centred feet conversion of
# scenes, and the SceneStream's frames and results <-> the stream tracks' types (gRPC-free, in
# server/stream), shared by the server and the clients.
add_library(trajpred_api codec/scene_codec.cc codec/stream_codec.cc)
target_include_directories(trajpred_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_api
  PUBLIC trajpred_proto trajpred_model trajpred_stream_core absl::strings absl::flat_hash_map)
trajpred_apply_warnings(trajpred_api)
