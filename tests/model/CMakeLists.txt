trajpred_test(model_tests
  SOURCES layers_test.cc layer_table_test.cc predictor_test.cc safetensors_test.cc
    packed_kernels_test.cc
    model_file_test.cc
  LIBS trajpred_model
  LABELS "asan;tsan")

# Counts allocations by wrapping malloc at link time, which the sanitizers' own malloc
# interception does not mix with: release builds only.
if(NOT TRAJPRED_SANITIZE)
  trajpred_test(model_allocation_tests
    SOURCES allocation_test.cc
    LIBS trajpred_model)
  target_link_options(model_allocation_tests PRIVATE -Wl,--wrap=malloc)
  # The replacement operator new/delete pair is malloc/free on purpose.
  target_compile_options(model_allocation_tests PRIVATE -Wno-mismatched-new-delete)
endif()
