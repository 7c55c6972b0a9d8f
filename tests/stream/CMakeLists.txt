# The SceneStream tests: the per-stream track core in-process, the real server end to end.
trajpred_test(stream_tracks_tests
  SOURCES stream_tracks_test.cc
  LIBS trajpred_stream_core
  LABELS "asan")

trajpred_test(stream_e2e_tests
  SOURCES stream_e2e_test.cc
  LIBS trajpred_server_testing trajpred_replay_lib trajpred_ngsim trajpred_api
  LABELS "asan")
add_dependencies(stream_e2e_tests trajpred-server)

trajpred_test(replay_cli_tests
  SOURCES replay_cli_test.cc
  LIBS trajpred_server_testing trajpred_ngsim
  LABELS "asan")
target_compile_definitions(replay_cli_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>")
add_dependencies(replay_cli_tests trajpred-server trajpred-client)

trajpred_test(neighbour_search_tests
  SOURCES neighbour_search_test.cc
  LIBS trajpred_scene
  LABELS "asan")

trajpred_test(stream_scale_tests
  SOURCES stream_scale_test.cc
  LIBS trajpred_server_testing trajpred_stream_core trajpred_api trajpred_client_lib
  LABELS "asan")
add_dependencies(stream_scale_tests trajpred-server)
