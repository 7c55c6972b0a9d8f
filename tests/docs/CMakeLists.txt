# The command lines shown in README.md and docs/*.md, checked against the binaries' flags.
if(Python3_EXECUTABLE)
  add_test(NAME doc_commands
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/doc_commands_test.py
      --source ${PROJECT_SOURCE_DIR} --build ${PROJECT_BINARY_DIR})
endif()
