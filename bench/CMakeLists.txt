# Benchmarks (Google Benchmark); results and commands in docs/BENCHMARKS.md.
set(TRAJPRED_SHARED_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data CACHE PATH
    "Where the shared NGSIM chunk lives (tests skip, saying so, when it is absent)")

add_executable(ngsim_bench ngsim_bench.cc)
target_link_libraries(ngsim_bench PRIVATE trajpred_ngsim benchmark::benchmark ZLIB::ZLIB absl::str_format)
target_compile_definitions(ngsim_bench PRIVATE TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}")
trajpred_target(ngsim_bench)

# The model core beside PyTorch: bench/run_model_bench.py runs both.
add_executable(model_bench model_bench.cc)
target_link_libraries(model_bench PRIVATE trajpred_model benchmark::benchmark absl::strings)
trajpred_target(model_bench)

add_executable(train_bench train_bench.cc)
target_link_libraries(train_bench PRIVATE trajpred_training)
trajpred_target(train_bench)

# SceneStream throughput and latency on the shared chunk, against an in-process Server.
add_executable(stream_bench stream_bench.cc)
target_link_libraries(stream_bench PRIVATE trajpred_server trajpred_replay_lib trajpred_util)
target_compile_definitions(stream_bench PRIVATE TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}")
trajpred_target(stream_bench)

# The soak: the real trajpred-server under every kind of load at once, failing on a leak or a
# wrong answer (tests/soak runs it for 60 s; docs/BENCHMARKS.md, "## Soak", for 30 minutes).
add_library(trajpred_soak_lib soak_frames.cc soak_growth.cc soak_load.cc soak_metrics.cc
  soak_reloads.cc soak_server.cc soak_tally.cc)
target_include_directories(trajpred_soak_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_soak_lib PUBLIC trajpred_replay_lib trajpred_client_lib
  trajpred_model trajpred_util trajpred_proto absl::status absl::statusor absl::time)
trajpred_target(trajpred_soak_lib)

add_executable(trajpred-soak soak.cc)
target_link_libraries(trajpred-soak PRIVATE trajpred_soak_lib absl::flags)
trajpred_target(trajpred-soak)
add_dependencies(trajpred-soak trajpred-server)

# The wire forms of a BatchPredict request: bytes, parse + conversion time, precision at 10^6 m.
add_executable(wire_bench wire_bench.cc)
target_link_libraries(wire_bench PRIVATE trajpred_api trajpred_client_lib)
trajpred_target(wire_bench)

# The floor under Predict's latency: a bare gRPC server answering a fixed trajectory.
add_executable(floor_server floor_server.cc)
target_link_libraries(floor_server PRIVATE trajpred_proto absl::strings absl::synchronization)
trajpred_target(floor_server)

# What Abseil's deadlock detection costs a lock (Debian's Abseil keeps it on).
add_executable(mutex_bench mutex_bench.cc)
target_link_libraries(mutex_bench PRIVATE absl::synchronization)
trajpred_target(mutex_bench)
