# The soak, trajpred-soak: the real trajpred-server under every kind of load at once, failing on a
# leak or a wrong answer. Its rules on made-up inputs, and a 60 s run against the built server
# (docs/BENCHMARKS.md, "## Soak", runs it for 30 minutes). The run asserts no timing, only the
# failure and growth rules, so a loaded machine slows it but does not fail it. Label "soak": in
# the release suite. The sanitizer presets select their tests by the labels asan and tsan, so
# they do not build it.
if(NOT TRAJPRED_SANITIZE)
  add_library(trajpred_soak_lib soak_frames.cc soak_growth.cc soak_load.cc soak_metrics.cc
    soak_proc_stats.cc soak_reloads.cc soak_tally.cc)
  target_link_libraries(trajpred_soak_lib PUBLIC trajpred_replay_lib trajpred_client_lib
    trajpred_model trajpred_util trajpred_proto absl::status absl::statusor absl::time)
  trajpred_apply_warnings(trajpred_soak_lib)

  add_executable(trajpred-soak soak.cc)
  target_link_libraries(trajpred-soak PRIVATE trajpred_soak_lib trajpred_child_server absl::flags)
  target_compile_definitions(trajpred-soak PRIVATE
    TRAJPRED_SERVER_BINARY="$<TARGET_FILE:trajpred-server>")
  trajpred_apply_warnings(trajpred-soak)
  add_dependencies(trajpred-soak trajpred-server)

  trajpred_test(soak_rules_tests
    SOURCES soak_rules_test.cc
    LIBS trajpred_soak_lib
    LABELS "soak")

  add_test(NAME soak_60s
    COMMAND trajpred-soak --duration=60s
      --ngsim=${TRAJPRED_SHARED_DATA_DIR}/ngsim/us101-0750am-0805am-first65535.csv)
  # 60 s of load, the drain (at most the 10 s grace period + 5 s) and the start, with room for a
  # machine running other tests beside it.
  set_tests_properties(soak_60s PROPERTIES LABELS "soak" TIMEOUT 300)

  # A server that refuses the soak's batches (fewer scenes allowed than it sends) must fail it,
  # naming the code, so that a passing soak means something.
  add_test(NAME soak_detects_failed_calls
    COMMAND trajpred-soak --duration=10s --sample_interval=1s
      --server_args=--max_batch_scenes=16
      --ngsim=${TRAJPRED_SHARED_DATA_DIR}/ngsim/us101-0750am-0805am-first65535.csv)
  set_tests_properties(soak_detects_failed_calls PROPERTIES LABELS "soak" TIMEOUT 120
    PASS_REGULAR_EXPRESSION "FAIL: [0-9]+ failed calls.*BatchPredict: INVALID_ARGUMENT: scenes")
endif()
