# The SceneStream service. The per-stream tracks are a library without gRPC or threads (tested
# in-process, and used by the stream codec in proto/codec); the frame pipeline (workers, chunk
# gate, jobs) has no gRPC service either (tested in-process under TSan); the reactor and the
# service sit on top, served by the Server.
add_library(trajpred_stream_core stream_tracks.cc)
target_include_directories(trajpred_stream_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_stream_core PUBLIC trajpred_scene absl::status absl::strings)
trajpred_apply_warnings(trajpred_stream_core)

add_library(trajpred_stream_pipeline chunk_gate.cc frame_pipeline.cc stream_workers.cc)
target_link_libraries(trajpred_stream_pipeline
  PUBLIC trajpred_stream_core trajpred_api trajpred_server_lib absl::time)
trajpred_apply_warnings(trajpred_stream_pipeline)

add_library(trajpred_stream_lib stream_reactor.cc stream_service.cc)
target_link_libraries(trajpred_stream_lib PUBLIC trajpred_stream_pipeline trajpred_server_lib)
trajpred_apply_warnings(trajpred_stream_lib)
