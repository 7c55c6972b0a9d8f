# Synthetic traffic in every file shape, for the tests of the readers and of what is built on them.
add_library(trajpred_tracks_testing STATIC synthetic_traffic.cc)
target_link_libraries(trajpred_tracks_testing
  PUBLIC trajpred_tracks GTest::gtest absl::str_format)
trajpred_apply_warnings(trajpred_tracks_testing)

trajpred_test(tracks_tests
  SOURCES frame_index_test.cc ngsim_reader_test.cc problem_log_test.cc sumo_fcd_reader_test.cc
  LIBS trajpred_tracks_testing trajpred_gzip_testing
  LABELS "asan")
