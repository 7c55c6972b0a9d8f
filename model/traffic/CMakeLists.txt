#Traffic as distributions(speed, headway, lane changes, lateral offset, neighbour occupancy)
#read from recorded tracks of any source, and the distances between two such sets.
add_library(trajpred_traffic traffic_stats.cc)
    target_link_libraries(trajpred_traffic PUBLIC trajpred_tracks trajpred_scene absl::span)
        trajpred_apply_warnings(trajpred_traffic)
