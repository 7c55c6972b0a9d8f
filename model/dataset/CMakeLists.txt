# The dataset of pieces, its file format (written by `trajpred dataset` and `trajpred merge`, read
# by the trainer and every other command), how files made from it record their provenance, and
# the tools on it: mixing datasets and describing their pieces.
add_library(trajpred_dataset dataset_file.cc provenance.cc merge.cc piece_statistics.cc)
target_link_libraries(trajpred_dataset
  PUBLIC trajpred_model
  PRIVATE nlohmann_json::nlohmann_json)
trajpred_apply_warnings(trajpred_dataset)

# Building a dataset from recorded tracks: ego selection, pieces, the split, and the builder
# that runs them over files (`trajpred dataset`).
add_library(trajpred_dataset_builder
  ego_selection.cc
  pieces.cc
  split.cc
  dataset_builder.cc
)
target_link_libraries(trajpred_dataset_builder
  PUBLIC trajpred_dataset trajpred_tracks trajpred_scene absl::span)
trajpred_apply_warnings(trajpred_dataset_builder)
