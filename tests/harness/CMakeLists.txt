# How the tests and the soak start trajpred-server: ChildServer (C++, trajpred_child_server) and
# child_server.py (Python, with the pytest fixtures of server_fixtures.py on it).
add_library(trajpred_child_server child_server.cc)
target_include_directories(trajpred_child_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_child_server
  PUBLIC absl::status absl::statusor absl::time
  PRIVATE absl::strings)
trajpred_apply_warnings(trajpred_child_server)

trajpred_test(child_server_tests
  SOURCES child_server_test.cc
  LIBS trajpred_child_server
  LABELS "asan")
target_compile_definitions(child_server_tests PRIVATE
  TRAJPRED_SERVER_BINARY="$<TARGET_FILE:trajpred-server>")
add_dependencies(child_server_tests trajpred-server)
