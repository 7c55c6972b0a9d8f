# Gzip for the tests of the readers that inflate (tests/tracks, tests/util).
add_library(trajpred_gzip_testing STATIC gzip_testing.cc)
target_include_directories(trajpred_gzip_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_gzip_testing PUBLIC GTest::gtest PRIVATE ZLIB::ZLIB)
trajpred_apply_warnings(trajpred_gzip_testing)

trajpred_test(util_tests
  SOURCES cpu_limit_test.cc decimal_test.cc flags_test.cc gzip_test.cc random_test.cc
          read_flag_file_test.cc version_test.cc
  LIBS trajpred_util trajpred_gzip_testing absl::flags
  LABELS "asan")
