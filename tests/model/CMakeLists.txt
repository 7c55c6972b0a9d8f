trajpred_test(model_tests
  SOURCES layers_test.cc layer_table_test.cc predictor_test.cc safetensors_test.cc
    packed_kernels_test.cc bf16_kernels_test.cc
    model_file_test.cc trained_range_test.cc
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

# The portable build's proof that only the run-time-selected kernels use AVX (the script says
# how). A -march=native build is AVX throughout, so there is nothing to prove there.
if(Python3_EXECUTABLE AND NOT TRAJPRED_NATIVE)
  add_test(NAME isa_symbols
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/isa_symbols_test.py
      $<TARGET_FILE:trajpred_model> $<TARGET_FILE:model_tests>
      $<$<TARGET_EXISTS:trajpred-server>:$<TARGET_FILE:trajpred-server>>
      $<$<TARGET_EXISTS:trajpred>:$<TARGET_FILE:trajpred>>)
endif()
