# The client binaries against the real server (ASan+UBSan in CI), and the replay library unit by
# unit.
trajpred_test(client_cli_tests
  SOURCES client_cli_test.cc
  LIBS trajpred_server_testing trajpred_client_lib trajpred_api trajpred_util
       nlohmann_json::nlohmann_json
  LABELS "asan")
target_compile_definitions(client_cli_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>"
  TRAJPRED_LOAD_BINARY="$<TARGET_FILE:trajpred-load>")
add_dependencies(client_cli_tests trajpred-server trajpred-client trajpred-load)

trajpred_test(load_cli_tests
  SOURCES load_cli_test.cc
  LIBS trajpred_server_testing trajpred_util nlohmann_json::nlohmann_json
  LABELS "asan")
target_compile_definitions(load_cli_tests PRIVATE
  TRAJPRED_LOAD_BINARY="$<TARGET_FILE:trajpred-load>")
add_dependencies(load_cli_tests trajpred-server trajpred-load)

# Three server replicas on 127.0.0.1-3 behind round_robin: spread, a replica killed or drained
# under load, a replayed stream moving to another replica.
trajpred_test(replicas_tests
  SOURCES replicas_test.cc
  LIBS trajpred_server_testing trajpred_util nlohmann_json::nlohmann_json
  LABELS "asan")
target_compile_definitions(replicas_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>"
  TRAJPRED_LOAD_BINARY="$<TARGET_FILE:trajpred-load>")
add_dependencies(replicas_tests trajpred-server trajpred-client trajpred-load)

# A 5,000-vehicle corridor in 3 sections over 3 replicas on 127.0.0.1-3: the answers of one
# stream, a section's replica killed mid-run, separate clients spread over the replicas.
trajpred_test(sections_tests
  SOURCES sections_test.cc
  LIBS trajpred_server_testing trajpred_replay_lib trajpred_tracks_testing trajpred_util)
target_compile_definitions(sections_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>")
add_dependencies(sections_tests trajpred-server trajpred-client)

# trajpred-client replay and score against the real server: the report on the shared chunk, the
# progress line, the predictions file read back by Python and against the offline pieces, flag
# and file errors, a draining server.
trajpred_test(replay_cli_tests
  SOURCES replay_cli_test.cc
  LIBS trajpred_server_testing trajpred_dataset_builder
  LABELS "asan")
target_compile_definitions(replay_cli_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>")
add_dependencies(replay_cli_tests trajpred-server trajpred-client)

# The replay library (client/replay_*.h), unit by unit; the stream replayer against a scripted
# SceneStream service on 127.0.0.1.
trajpred_test(replay_tests
  SOURCES replay_options_test.cc replay_input_test.cc replay_frames_test.cc
          replay_stream_test.cc replay_sections_test.cc replay_progress_test.cc replay_tally_test.cc
          replay_report_test.cc replay_rmse_test.cc replay_predictions_test.cc
          replay_offline_test.cc replay_traffic.cc
  LIBS trajpred_replay_lib trajpred_tracks_testing trajpred_gzip_testing trajpred_model
  LABELS "asan")

# The connection's pure helpers.
trajpred_test(client_connection_tests
  SOURCES connection_test.cc
  LIBS trajpred_client_connection
  LABELS "asan")
