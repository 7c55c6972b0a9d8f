# The clients: trajpred-client (predict, batch, info, health) and trajpred-load.
add_library(trajpred_client_lib
  generated_scenes.cc
)
target_include_directories(trajpred_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_client_lib PUBLIC trajpred_model trajpred_proto)
trajpred_target(trajpred_client_lib)
