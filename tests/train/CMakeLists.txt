# The `trajpred` commands end to end: each test runs the built binary.
add_library(trajpred_cli_testing STATIC trajpred_cli.cc)
target_link_libraries(trajpred_cli_testing PUBLIC absl::strings GTest::gtest)
target_include_directories(trajpred_cli_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(trajpred_cli_testing PRIVATE TRAJPRED_CLI="$<TARGET_FILE:trajpred>")
trajpred_apply_warnings(trajpred_cli_testing)

trajpred_test(train_cli_tests
  SOURCES cli_test.cc dataset_command_test.cc merge_command_test.cc dataset_stats_command_test.cc
    traffic_stats_command_test.cc
  LIBS trajpred_cli_testing trajpred_tracks_testing trajpred_training trajpred_dataset
       trajpred_util nlohmann_json::nlohmann_json
  LABELS "asan")
add_dependencies(train_cli_tests trajpred)
