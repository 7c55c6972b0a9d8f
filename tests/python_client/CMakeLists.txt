# The Python client package (python/) against the real server: answers equal the C++ client's,
# errors, streams, replicas, the PyTorch reference, and `pip install`.

# The package with its stubs, importable from the build tree (PYTHONPATH=build/.../python); the
# Python tests of tests/deploy and tests/sumo import it too.
file(GLOB TRAJPRED_PYTHON_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/trajpred_client/*.py)
file(GLOB TRAJPRED_PYTHON_PROTOS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/proto/trajpred/v1/*.proto
     ${PROJECT_SOURCE_DIR}/proto/grpc/health/v1/*.proto)
if(Python3_EXECUTABLE)
  set(stamp ${PROJECT_BINARY_DIR}/python/trajpred_client/_proto/__init__.py)
  add_custom_command(
    OUTPUT ${stamp}
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/python/build_stubs.py
      --out ${PROJECT_BINARY_DIR}/python --proto_dir ${PROJECT_SOURCE_DIR}/proto
    DEPENDS ${PROJECT_SOURCE_DIR}/python/build_stubs.py ${TRAJPRED_PYTHON_SOURCES}
            ${TRAJPRED_PYTHON_PROTOS}
    COMMENT "trajpred_client: stubs from proto/ into the build tree")
  add_custom_target(trajpred_python ALL DEPENDS ${stamp})

  # pytest exits 5 when it collected no test: that fails the run like any other non-zero code.
  add_test(NAME python_client
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_client PROPERTIES
    LABELS "asan" TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR};TRAJPRED_SHARED_DATA_DIR=${TRAJPRED_SHARED_DATA_DIR}")
endif()
