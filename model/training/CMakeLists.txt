# Training and evaluation of the neural architectures, on the layers the server runs.
add_library(trajpred_training
  adam.cc
  augmentation.cc
  checkpoint.cc
  evaluation.cc
  layer_groups.cc
  model_gradients.cc
  synthetic_dataset.cc
  test_vehicle_masking.cc
  time_blocked_folds.cc
  trainer.cc
  vehicle_folds.cc
)
target_include_directories(trajpred_training PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_training PUBLIC trajpred_model absl::statusor absl::strings)
trajpred_apply_warnings(trajpred_training)
