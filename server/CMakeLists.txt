# The prediction server. The registry, reload and batching core is a library without gRPC
# services (tested in-process under TSan); the gRPC services sit on top, then the Server that
# wires them all (started in-process by tests and benchmarks), and main.
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(gRPC CONFIG REQUIRED)

add_library(trajpred_server_core
  inference_queue.cc
  model_registry.cc
  model_watcher.cc
)
target_include_directories(trajpred_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_server_core PUBLIC trajpred_model absl::synchronization absl::time)
trajpred_apply_warnings(trajpred_server_core)

add_library(trajpred_server_lib
  event_log.cc
  metrics.cc
  prediction_service.cc
  protobuf_log.cc
  rpc_common.cc
  token_check.cc
  unary_call.cc
)
target_include_directories(trajpred_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_server_lib
  PUBLIC trajpred_server_core trajpred_api prometheus-cpp::core
  PRIVATE nlohmann_json::nlohmann_json trajpred_util)
trajpred_apply_warnings(trajpred_server_lib)

add_subdirectory(stream)

add_library(trajpred_server
  listen_address.cc
  listener_watch.cc
  server.cc
)
target_link_libraries(trajpred_server
  PUBLIC trajpred_server_lib trajpred_stream_lib absl::status absl::statusor absl::time
  PRIVATE prometheus-cpp::pull gRPC::grpc++_reflection trajpred_util)
trajpred_apply_warnings(trajpred_server)

add_executable(trajpred-server main.cc)
target_link_libraries(trajpred-server PRIVATE trajpred_server trajpred_util)
trajpred_apply_warnings(trajpred-server)
