trajpred_test(ngsim_tests
  SOURCES dataset_file_test.cc
  LIBS trajpred_dataset
  LABELS "asan")
