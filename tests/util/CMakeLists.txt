trajpred_test(util_tests
  SOURCES flags_test.cc version_test.cc
  LIBS trajpred_util absl::flags
  LABELS "asan")
