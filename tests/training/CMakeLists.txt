trajpred_test(training_tests
  SOURCES gradient_check_test.cc trainer_test.cc vehicle_folds_test.cc augmentation_test.cc
    fine_tuning_test.cc time_blocked_folds_test.cc test_vehicle_masking_test.cc
  LIBS trajpred_training
  LABELS "asan")

trajpred_test(training_parity_tests
  SOURCES pytorch_parity_test.cc
  LIBS trajpred_training
  LABELS "asan")
target_compile_definitions(training_parity_tests PRIVATE TRAJPRED_PYTHON="${Python3_EXECUTABLE}")
