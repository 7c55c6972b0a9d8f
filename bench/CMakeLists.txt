# Benchmarks; results and commands in docs/BENCHMARKS.md.
add_executable(train_bench train_bench.cc)
target_link_libraries(train_bench PRIVATE trajpred_training)
trajpred_target(train_bench)
