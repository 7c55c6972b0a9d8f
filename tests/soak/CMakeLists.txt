# The soak (bench/soak.cc): its rules on made-up inputs, and a 60 s run against the built server
# (label "soak"; in the release suite, not in the sanitizer presets, which build no benchmarks).
# The run asserts no timing, only the failure and growth rules, so a loaded machine slows it but
# does not fail it.
if(TARGET trajpred-soak)
  trajpred_test(soak_rules_tests
    SOURCES soak_rules_test.cc
    LIBS trajpred_soak_lib
    LABELS "soak")

  add_test(NAME soak_60s
    COMMAND trajpred-soak --server=$<TARGET_FILE:trajpred-server> --duration=60s
      --ngsim=${TRAJPRED_SHARED_DATA_DIR}/ngsim/us101-0750am-0805am-first65535.csv)
  # 60 s of load, the drain (at most the 10 s grace period + 5 s) and the start, with room for a
  # machine running other tests beside it.
  set_tests_properties(soak_60s PROPERTIES LABELS "soak" TIMEOUT 300)

  # A server that refuses the soak's batches (fewer scenes allowed than it sends) must fail it,
  # naming the code, so that a passing soak means something.
  add_test(NAME soak_detects_failed_calls
    COMMAND trajpred-soak --server=$<TARGET_FILE:trajpred-server> --duration=10s
      --sample_interval=1s --server_args=--max_batch_scenes=16
      --ngsim=${TRAJPRED_SHARED_DATA_DIR}/ngsim/us101-0750am-0805am-first65535.csv)
  set_tests_properties(soak_detects_failed_calls PROPERTIES LABELS "soak" TIMEOUT 120
    PASS_REGULAR_EXPRESSION "FAIL: [0-9]+ failed calls.*BatchPredict: INVALID_ARGUMENT: scenes")
endif()
