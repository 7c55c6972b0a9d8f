# The `trajpred` commands end to end: each test runs the built binary.
add_library(trajpred_cli_testing STATIC trajpred_cli.cc)
target_link_libraries(trajpred_cli_testing PUBLIC absl::strings GTest::gtest)
target_include_directories(trajpred_cli_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(trajpred_cli_testing PRIVATE TRAJPRED_CLI="$<TARGET_FILE:trajpred>")
trajpred_apply_warnings(trajpred_cli_testing)

trajpred_test(train_cli_tests
  SOURCES cli_test.cc dataset_command_test.cc merge_command_test.cc dataset_stats_command_test.cc
    traffic_stats_command_test.cc crossval_command_test.cc
  LIBS trajpred_cli_testing trajpred_tracks_testing trajpred_training trajpred_dataset
       trajpred_util nlohmann_json::nlohmann_json
  LABELS "asan")
add_dependencies(train_cli_tests trajpred)

# The shipped weights against a retrain by this tree from their own record
# (scripts/check_shipped_weights.py). The default suite checks the default model, the CNN-LSTM
# fine-tuned from models/pretrained/ (its fine-tuning: 1-3 minutes of training CPU); every shipped model, about 10 minutes of training on a quiet machine
# (their recorded training_seconds add up to 550 s), is label "provenance", left out of the
# release test preset and run by `ctest --preset provenance`. Both skip without the shared NGSIM
# chunk.
if(Python3_EXECUTABLE)
  set(check_weights ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_shipped_weights.py
    --trajpred=$<TARGET_FILE:trajpred> --data=${TRAJPRED_SHARED_DATA_DIR}/ngsim --skip_code=77)
  add_test(NAME shipped_weights_default
    COMMAND ${check_weights} ${PROJECT_SOURCE_DIR}/models/cnn_lstm_sumo_finetuned_us101.safetensors)
  set_tests_properties(shipped_weights_default PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)
  add_test(NAME shipped_weights_all COMMAND ${check_weights} --all_differences)
  set_tests_properties(shipped_weights_all PROPERTIES
    LABELS "provenance" TIMEOUT 3600 SKIP_RETURN_CODE 77)
endif()
