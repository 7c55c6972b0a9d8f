# The server's tests: the concurrent core in-process (TSan), the Server in-process and the real
# binary end to end (ASan+UBSan: gRPC from Debian is not TSan-instrumented, and its hand-offs
# between threads, through its own uninstrumented locks, would read as races). The Python
# client's tests are in tests/python_client.
add_library(trajpred_server_testing server_process.cc batch_load.cc)
target_link_libraries(trajpred_server_testing PUBLIC trajpred_child_server trajpred_model
  trajpred_proto trajpred_client_lib GTest::gtest)
target_compile_definitions(trajpred_server_testing PRIVATE
  TRAJPRED_SERVER_BINARY="$<TARGET_FILE:trajpred-server>")
trajpred_apply_warnings(trajpred_server_testing)

# The fixture of the in-process Server tests (server_tests, server_hardening_tests).
add_library(trajpred_in_process_server_testing in_process_server.cc)
target_link_libraries(trajpred_in_process_server_testing PUBLIC trajpred_server
  trajpred_server_testing GTest::gtest)
trajpred_apply_warnings(trajpred_in_process_server_testing)

trajpred_test(server_e2e_tests
  SOURCES e2e_test.cc
  LIBS trajpred_server_testing trajpred_server_lib trajpred_client_lib
  LABELS "asan")
add_dependencies(server_e2e_tests trajpred-server)

trajpred_test(server_trained_range_tests
  SOURCES trained_range_e2e_test.cc
  LIBS trajpred_server_testing trajpred_training trajpred_api
  LABELS "asan")
add_dependencies(server_trained_range_tests trajpred-server)

trajpred_test(server_tests
  SOURCES server_test.cc
  LIBS trajpred_in_process_server_testing trajpred_client_lib
  LABELS "asan")

trajpred_test(server_cli_tests
  SOURCES server_cli_test.cc
  LIBS trajpred_server_testing
  LABELS "asan")
target_compile_definitions(server_cli_tests PRIVATE
  TRAJPRED_SERVER_BINARY="$<TARGET_FILE:trajpred-server>")
add_dependencies(server_cli_tests trajpred-server)

trajpred_test(server_core_tests
  SOURCES model_registry_test.cc inference_queue_test.cc
  LIBS trajpred_server_core
  LABELS "asan;tsan")

trajpred_test(server_reload_tests
  SOURCES reload_test.cc
  LIBS trajpred_server_testing trajpred_server_lib trajpred_client_lib
  LABELS "asan")
add_dependencies(server_reload_tests trajpred-server)

trajpred_test(server_security_tests
  SOURCES security_test.cc
  LIBS trajpred_server_testing trajpred_client_lib
  LABELS "asan")
add_dependencies(server_security_tests trajpred-server)

trajpred_test(server_hardening_tests
  SOURCES hardening_test.cc
  LIBS trajpred_in_process_server_testing trajpred_client_lib
  LABELS "asan")
add_dependencies(server_hardening_tests trajpred-server)

trajpred_test(server_slow_reader_tests
  SOURCES slow_reader_test.cc
  LIBS trajpred_in_process_server_testing trajpred_server_testing trajpred_client_lib
  LABELS "asan")

trajpred_test(rpc_common_tests
  SOURCES rpc_common_test.cc
  LIBS trajpred_server_lib
  LABELS "asan")
