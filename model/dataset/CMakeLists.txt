# The dataset of pieces, its file format (what `trajpred dataset` writes and the trainer reads)
# and how files made from it record their provenance.
add_library(trajpred_dataset dataset_file.cc provenance.cc)
target_link_libraries(trajpred_dataset
  PUBLIC trajpred_model
  PRIVATE nlohmann_json::nlohmann_json)
trajpred_target(trajpred_dataset)
