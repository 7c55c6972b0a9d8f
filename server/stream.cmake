# The SceneStream service: the per-stream track core without gRPC (tested in-process)
# and the gRPC service on top, served by the Server.
add_library(trajpred_stream_core stream_tracks.cc)
target_include_directories(trajpred_stream_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_stream_core PUBLIC trajpred_scene absl::status absl::strings)
trajpred_target(trajpred_stream_core)

add_library(trajpred_stream_lib stream_service.cc stream_workers.cc)
target_link_libraries(trajpred_stream_lib PUBLIC trajpred_stream_core trajpred_server_lib)
trajpred_target(trajpred_stream_lib)
