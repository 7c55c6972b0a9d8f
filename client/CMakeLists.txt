# The clients: trajpred-client (predict, batch, info, health) and trajpred-load.
add_library(trajpred_client_lib
  generated_scenes.cc
)
target_include_directories(trajpred_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_client_lib PUBLIC trajpred_model trajpred_proto)
trajpred_target(trajpred_client_lib)

add_library(trajpred_client_connection connection.cc scene_json.cc)
target_include_directories(trajpred_client_connection PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_client_connection
  PUBLIC trajpred_proto trajpred_cli_args trajpred_model
  PRIVATE nlohmann_json::nlohmann_json)
trajpred_target(trajpred_client_connection)

# predict --ngsim uses the NGSIM pipeline (model/ngsim) when it is part of the build.
add_executable(trajpred-client client_main.cc)
target_link_libraries(trajpred-client PRIVATE trajpred_client_connection trajpred_client_lib
  nlohmann_json::nlohmann_json)
if(TARGET trajpred_ngsim)
  add_library(trajpred_client_ngsim ngsim_scene.cc)
  target_link_libraries(trajpred_client_ngsim PUBLIC trajpred_ngsim trajpred_proto)
  target_include_directories(trajpred_client_ngsim PUBLIC ${PROJECT_SOURCE_DIR})
  trajpred_target(trajpred_client_ngsim)
  target_link_libraries(trajpred-client PRIVATE trajpred_client_ngsim)
  target_compile_definitions(trajpred-client PRIVATE TRAJPRED_CLIENT_WITH_NGSIM=1)
endif()
trajpred_target(trajpred-client)

# replay: an NGSIM file streamed to SceneStream.
add_library(trajpred_replay_lib replay_frames.cc)
target_include_directories(trajpred_replay_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(trajpred_replay_lib PUBLIC trajpred_ngsim trajpred_proto)
trajpred_target(trajpred_replay_lib)
target_sources(trajpred-client PRIVATE replay.cc)
target_link_libraries(trajpred-client PRIVATE trajpred_replay_lib)

add_executable(trajpred-load load_main.cc)
target_link_libraries(trajpred-load PRIVATE trajpred_client_connection trajpred_client_lib
  trajpred_server_lib nlohmann_json::nlohmann_json)
trajpred_target(trajpred-load)
