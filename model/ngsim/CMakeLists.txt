# The NGSIM pipeline: reading the three shapes, neighbours, ego selection, pieces, splits.
add_library(trajpred_ngsim
  ngsim_reader.cc
  ego_selection.cc
  pieces.cc
  split.cc
  dataset_builder.cc
)
target_link_libraries(trajpred_ngsim
  PUBLIC trajpred_model trajpred_scene trajpred_dataset absl::span
  PRIVATE ZLIB::ZLIB)
trajpred_target(trajpred_ngsim)
