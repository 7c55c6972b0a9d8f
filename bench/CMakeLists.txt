# Benchmarks (Google Benchmark) and their servers; results and commands in docs/BENCHMARKS.md.
# The Python drivers beside them (bench/*.py, bench/sumo/) run these and the built binaries.

add_executable(ngsim_bench ngsim_bench.cc)
target_link_libraries(ngsim_bench PRIVATE trajpred_dataset_builder trajpred_util benchmark::benchmark ZLIB::ZLIB absl::str_format)
target_compile_definitions(ngsim_bench PRIVATE TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}")
trajpred_apply_warnings(ngsim_bench)

# The model core beside PyTorch: bench/run_model_bench.py runs both.
add_executable(model_bench model_bench.cc)
target_link_libraries(model_bench PRIVATE trajpred_model trajpred_util benchmark::benchmark absl::strings)
trajpred_apply_warnings(model_bench)

add_executable(train_bench train_bench.cc)
target_link_libraries(train_bench PRIVATE trajpred_training)
trajpred_apply_warnings(train_bench)

# SceneStream throughput and latency on the shared chunk, against an in-process Server.
add_executable(stream_bench stream_bench.cc synthetic_frames.cc)
target_link_libraries(stream_bench PRIVATE trajpred_server trajpred_replay_lib trajpred_util)
target_compile_definitions(stream_bench PRIVATE TRAJPRED_SHARED_DATA_DIR="${TRAJPRED_SHARED_DATA_DIR}")
trajpred_apply_warnings(stream_bench)

# The wire forms of a BatchPredict request: bytes, parse + conversion time, precision at 10^6 m.
add_executable(wire_bench wire_bench.cc)
target_link_libraries(wire_bench PRIVATE trajpred_api trajpred_client_lib trajpred_util)
trajpred_apply_warnings(wire_bench)

# The floor under Predict's latency: a bare gRPC server answering a fixed trajectory.
add_executable(floor_server floor_server.cc)
target_link_libraries(floor_server PRIVATE trajpred_proto trajpred_util absl::strings absl::synchronization)
trajpred_apply_warnings(floor_server)

# What Abseil's deadlock detection costs a lock (Debian's Abseil keeps it on).
add_executable(mutex_bench mutex_bench.cc)
target_link_libraries(mutex_bench PRIVATE trajpred_util absl::synchronization)
trajpred_apply_warnings(mutex_bench)
