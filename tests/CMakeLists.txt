# Tests, one folder per part of the design, and the harness they start trajpred-server with.
# Labels choose what the sanitizer presets run: "asan" (model, pipeline, end-to-end) and "tsan"
# (the concurrent core).

# A GoogleTest binary linked with LIBS, its tests registered with ctest under LABELS.
function(trajpred_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}"
    TRAJPRED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  trajpred_apply_warnings(${name})
  # gtest_discover_tests flattens a list-valued property (LABELS "asan;tsan" would give the
  # tests the label "asan" and a stray property "tsan"), so the labels are joined into one,
  # e.g. "asan-tsan": the presets select by regular expression, which matches either part.
  list(JOIN ARG_LABELS "-" label)
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()

foreach(dir harness util model reference tracks scene traffic dataset training train codec server client
    stream docs python_client deploy sumo soak image bench)
  add_subdirectory(${dir})
endforeach()
