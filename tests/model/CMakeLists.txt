trajpred_test(model_tests
  SOURCES layers_test.cc predictor_test.cc safetensors_test.cc model_file_test.cc
  LIBS trajpred_model
  LABELS "asan;tsan")
