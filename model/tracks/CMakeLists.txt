# Recorded traffic of any source: NGSIM's three shapes and SUMO floating-car data read into the
# same tracks, and a recording indexed by frame.
add_library(trajpred_tracks
  track.cc
  problem_log.cc
  ngsim_reader.cc
  sumo_fcd_reader.cc
  track_file.cc
  frame_index.cc
)
target_link_libraries(trajpred_tracks
  PUBLIC trajpred_model trajpred_scene absl::span
  PRIVATE EXPAT::EXPAT absl::flat_hash_map)
trajpred_apply_warnings(trajpred_tracks)
