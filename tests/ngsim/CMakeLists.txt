add_library(trajpred_ngsim_testing STATIC synthetic_ngsim.cc)
target_link_libraries(trajpred_ngsim_testing PUBLIC trajpred_ngsim GTest::gtest absl::str_format PRIVATE ZLIB::ZLIB)
trajpred_target(trajpred_ngsim_testing)

trajpred_test(ngsim_tests
  SOURCES dataset_file_test.cc ngsim_reader_test.cc neighbours_test.cc ego_selection_test.cc
          pieces_test.cc split_test.cc dataset_builder_test.cc shared_chunk_test.cc
          sumo_fcd_reader_test.cc
  LIBS trajpred_ngsim_testing trajpred_ngsim trajpred_dataset ZLIB::ZLIB
  LABELS "asan")

# The CLI end to end (runs the trajpred binary).
trajpred_test(ngsim_cli_tests
  SOURCES dataset_command_test.cc
  LIBS trajpred_ngsim_testing trajpred_dataset nlohmann_json::nlohmann_json
  LABELS "asan")
add_dependencies(ngsim_cli_tests trajpred)
target_compile_definitions(ngsim_cli_tests PRIVATE TRAJPRED_CLI="$<TARGET_FILE:trajpred>")
