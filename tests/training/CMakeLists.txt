trajpred_test(training_tests
  SOURCES gradient_check_test.cc trainer_test.cc
  LIBS trajpred_training
  LABELS "asan")
