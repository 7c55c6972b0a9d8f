# Simulated corridors: scripts/sumo/ (the SUMO scenario generator and the TraCI bridge) against
# the real server, and fcd_tools.py's reshaping of FCD for the scale measurements (no SUMO
# needed for that one). Not labelled asan: the server's stream path is tested under the
# sanitizers by tests/python_client, and a sanitized server would only slow the lock-step run.
# The SUMO tests skip, saying so, when SUMO is not installed.
if(Python3_EXECUTABLE)
  add_test(NAME sumo_python
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}
      --ignore=${CMAKE_CURRENT_SOURCE_DIR}/test_calibration.py)
  set_tests_properties(sumo_python PROPERTIES
    TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_CLI=$<TARGET_FILE:trajpred>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR};TRAJPRED_SHARED_DATA_DIR=${TRAJPRED_SHARED_DATA_DIR}")
  # The calibrated preset against the real chunk: minutes of SUMO, so label "slow", which the
  # release and native test presets leave out (`ctest -L slow` in build/release runs it).
  add_test(NAME sumo_calibration_slow
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
      ${CMAKE_CURRENT_SOURCE_DIR}/test_calibration.py)
  set_tests_properties(sumo_calibration_slow PROPERTIES
    LABELS "slow"
    TIMEOUT 1200
    ENVIRONMENT "TRAJPRED_CLI=$<TARGET_FILE:trajpred>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR};TRAJPRED_SHARED_DATA_DIR=${TRAJPRED_SHARED_DATA_DIR}")
endif()
