# Benchmarks (Google Benchmark); results and commands in docs/BENCHMARKS.md.
add_executable(model_bench model_bench.cc)
target_link_libraries(model_bench PRIVATE trajpred_model benchmark::benchmark absl::strings)
trajpred_target(model_bench)
