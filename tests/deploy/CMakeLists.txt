# The operator's files in deploy/: the Grafana dashboard and the Prometheus rules against a live
# server's /metrics, the rules through promtool, and the kubernetes manifests checked against
# the API's types and run as the real server (no cluster).

find_program(PROMTOOL promtool DOC "Prometheus' promtool (Debian: prometheus)")

if(Python3_EXECUTABLE)
  add_test(NAME deploy_python
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(deploy_python PROPERTIES
    LABELS "asan" TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR};PROMTOOL=${PROMTOOL}")
endif()

if(PROMTOOL)
  add_test(NAME deploy_promtool_check
    COMMAND ${PROMTOOL} check rules ${PROJECT_SOURCE_DIR}/deploy/prometheus/rules.yaml)
  add_test(NAME deploy_promtool_test
    COMMAND ${PROMTOOL} test rules ${CMAKE_CURRENT_SOURCE_DIR}/rules_test.yaml)
else()
  message(WARNING "promtool not found (apt-get install prometheus): the alert rules are not tested")
endif()
