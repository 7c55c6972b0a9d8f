# Scenes of live or recorded traffic: the eight neighbours of an ego in one frame. Used by the
# dataset builder (model/dataset) and by the server's SceneStream alike, with no file format.
add_library(trajpred_scene neighbours.cc)
target_link_libraries(trajpred_scene PUBLIC trajpred_model absl::span absl::statusor)
trajpred_apply_warnings(trajpred_scene)
