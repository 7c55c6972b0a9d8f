# The clients: trajpred-client (predict, batch, info, list, health, example-scene, replay,
# score) and trajpred-load.

# Scenes on the wire: generated ones and JSON files.
add_library(trajpred_client_lib generated_scenes.cc scene_json.cc)
target_include_directories(trajpred_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_client_lib PUBLIC trajpred_model trajpred_proto
  PRIVATE nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred_client_lib)

# The connection flags and the channel, credentials and deadline they make.
add_library(trajpred_client_connection connection.cc)
target_include_directories(trajpred_client_connection PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_client_connection
  PUBLIC trajpred_proto trajpred_util absl::flags absl::time absl::status absl::statusor)
trajpred_apply_warnings(trajpred_client_connection)

# Replay as a library: an NGSIM or SUMO file as the frames a traffic centre would stream
# (replay_frames, also used by bench/stream_bench.cc and the soak), the replay's options and
# input, the stream replayer, its progress, tally and report, the predictions file, and the RMSE
# of the stream and of the offline pipeline on the same frames.
add_library(trajpred_replay_lib replay_frames.cc replay_input.cc replay_options.cc
  replay_stream.cc replay_sections.cc replay_progress.cc replay_tally.cc replay_report.cc replay_predictions.cc
  replay_rmse.cc replay_offline.cc)
target_include_directories(trajpred_replay_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_replay_lib
  PUBLIC trajpred_dataset_builder trajpred_proto trajpred_api trajpred_model trajpred_client_connection
         trajpred_scene absl::flat_hash_map absl::status absl::statusor absl::strings absl::str_format absl::span
  PRIVATE trajpred_util nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred_replay_lib)

add_executable(trajpred-client client_main.cc shared_flags.cc ngsim_scene.cc replay.cc)
target_link_libraries(trajpred-client PRIVATE trajpred_client_connection trajpred_client_lib
  trajpred_replay_lib trajpred_dataset_builder trajpred_api trajpred_util nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred-client)

# The --inprocess baseline runs the model and the wire codec, not the server.
add_executable(trajpred-load load_main.cc)
target_link_libraries(trajpred-load PRIVATE trajpred_client_connection trajpred_client_lib
  trajpred_api trajpred_model trajpred_util absl::synchronization nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred-load)
