# The NGSIM pipeline: reading the three shapes (and SUMO FCD into the same tracks), neighbours,
# ego selection, pieces, splits.
add_library(trajpred_ngsim
  ngsim_reader.cc
  sumo_fcd_reader.cc
  track_file.cc
  ego_selection.cc
  pieces.cc
  split.cc
  dataset_builder.cc
)
target_link_libraries(trajpred_ngsim
  PUBLIC trajpred_model trajpred_scene trajpred_dataset absl::span
  PRIVATE ZLIB::ZLIB EXPAT::EXPAT absl::flat_hash_map)
trajpred_target(trajpred_ngsim)
