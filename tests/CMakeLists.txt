# Tests, one folder per part of the design. Labels choose what the sanitizer presets run:
# "asan" (model, pipeline, end-to-end) and "tsan" (the concurrent core).
set(TRAJPRED_SHARED_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data CACHE PATH
    "Where the shared NGSIM chunk lives (tests skip, saying so, when it is absent)")

function(trajpred_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}"
    TRAJPRED_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  trajpred_target(${name})
  # gtest_discover_tests flattens a list-valued property (LABELS "asan;tsan" would give the
  # tests the label "asan" and a stray property "tsan"), so the labels are joined into one,
  # e.g. "asan-tsan": the presets select by regular expression, which matches either part.
  list(JOIN ARG_LABELS "-" label)
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()

foreach(dir util model reference ngsim training server client stream docs kit sumo soak image)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
