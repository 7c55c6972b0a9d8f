trajpred_test(training_gradient_tests
  SOURCES gradient_check_test.cc
  LIBS trajpred_training
  LABELS "asan")
