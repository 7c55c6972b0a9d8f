# The offline CLI `trajpred`: predict, dataset, merge, dataset-stats, train, evaluate, crossval,
# plot, traffic-stats.
add_executable(trajpred main.cc shared_flags.cc predict_command.cc dataset_command.cc
  merge_command.cc dataset_stats_command.cc
  train_command.cc training_flags.cc mix_inputs.cc crossval_tables.cc in_sample.cc evaluate_command.cc crossval_command.cc
  plot_command.cc traffic_stats_command.cc)
target_link_libraries(trajpred PRIVATE trajpred_model trajpred_dataset_builder trajpred_training
  trajpred_dataset trajpred_traffic trajpred_api trajpred_util absl::flags nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred)
