# The command lines shown in README.md, docs/*.md and docs/*/*.md (benchmarks/, results/),
# checked against the binaries' flags; docs/ARCHITECTURE.md's module tables, dependency list and
# page list, checked against the source tree and its CMakeLists; and every relative link and
# anchor of the pages, and their lengths (the last two need no build).
if(Python3_EXECUTABLE)
  add_test(NAME doc_commands
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/doc_commands_test.py
      --source ${PROJECT_SOURCE_DIR} --build ${PROJECT_BINARY_DIR})
  add_test(NAME architecture_doc
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/architecture_doc_test.py
      --source ${PROJECT_SOURCE_DIR})
  add_test(NAME doc_pages
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/doc_pages_test.py
      --source ${PROJECT_SOURCE_DIR})
endif()
