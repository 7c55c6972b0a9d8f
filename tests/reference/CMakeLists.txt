# Parity with the PyTorch reference (trajpred_ref.py): fixtures are generated at test time by
# make_parity_case.py with Debian's interpreter (the tests skip, saying why, without torch).
# The tests run once per kernel instruction set (TRAJPRED_ISA, model/kernels/isa.h), prefixed
# "baseline.", "avx2." and "avx512." (on a CPU without a set, its run uses the detected one).
add_executable(parity_test parity_test.cc)
target_link_libraries(parity_test PRIVATE trajpred_model nlohmann_json::nlohmann_json
  GTest::gtest GTest::gmock GTest::gtest_main)
target_compile_definitions(parity_test PRIVATE
  TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}"
  TRAJPRED_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TRAJPRED_PYTHON="${Python3_EXECUTABLE}"
  TRAJPRED_PARITY_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/make_parity_case.py")
trajpred_apply_warnings(parity_test)
foreach(isa baseline avx2 avx512)
  gtest_discover_tests(parity_test TEST_PREFIX "${isa}."
    PROPERTIES LABELS "asan" ENVIRONMENT "TRAJPRED_ISA=${isa}" DISCOVERY_TIMEOUT 60)
endforeach()
