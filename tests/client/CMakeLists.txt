# The client binaries against the real server (ASan+UBSan in CI).
trajpred_test(client_cli_tests
  SOURCES client_cli_test.cc
  LIBS trajpred_server_testing trajpred_client_lib trajpred_api trajpred_util
       nlohmann_json::nlohmann_json
  LABELS "asan")
target_compile_definitions(client_cli_tests PRIVATE
  TRAJPRED_CLIENT_BINARY="$<TARGET_FILE:trajpred-client>")
add_dependencies(client_cli_tests trajpred-server trajpred-client)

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
