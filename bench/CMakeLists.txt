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
