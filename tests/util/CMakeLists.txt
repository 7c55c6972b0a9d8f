trajpred_test(util_tests
  SOURCES cpu_limit_test.cc flags_test.cc version_test.cc
  LIBS trajpred_util absl::flags
  LABELS "asan")
