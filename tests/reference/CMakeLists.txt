# Parity with the PyTorch reference (trajpred_ref.py): fixtures are generated at test time by
# make_parity_case.py with Debian's interpreter (the tests skip, saying why, without torch).
trajpred_test(parity_test
  SOURCES parity_test.cc
  LIBS trajpred_model nlohmann_json::nlohmann_json
  LABELS "asan")
target_compile_definitions(parity_test PRIVATE
  TRAJPRED_PYTHON="${Python3_EXECUTABLE}"
  TRAJPRED_PARITY_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/make_parity_case.py")
