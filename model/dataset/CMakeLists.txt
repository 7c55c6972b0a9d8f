# The dataset of pieces and its file format: what `trajpred dataset` writes and the trainer reads.
add_library(trajpred_dataset dataset_file.cc file_bytes.cc)
target_link_libraries(trajpred_dataset
  PUBLIC trajpred_model
  PRIVATE nlohmann_json::nlohmann_json)
trajpred_target(trajpred_dataset)
