trajpred_test(dataset_tests
  SOURCES dataset_file_test.cc ego_selection_test.cc pieces_test.cc split_test.cc
          dataset_builder_test.cc shared_chunk_test.cc merge_test.cc piece_statistics_test.cc
  LIBS trajpred_tracks_testing trajpred_gzip_testing trajpred_dataset_builder
       nlohmann_json::nlohmann_json
  LABELS "asan")
