# The SceneStream tests: the per-stream track core and the frame pipeline in-process (the
# pipeline under TSan too: it is the stream's concurrent part), the real server end to end (one
# fixture, stream_server_test).
trajpred_test(stream_tracks_tests
  SOURCES stream_tracks_test.cc
  LIBS trajpred_stream_core
  LABELS "asan")

trajpred_test(stream_pipeline_tests
  SOURCES frame_pipeline_test.cc
  LIBS trajpred_stream_pipeline
  LABELS "asan;tsan")

add_library(trajpred_stream_testing stream_server_test.cc)
target_link_libraries(trajpred_stream_testing PUBLIC trajpred_server_testing trajpred_proto GTest::gtest)
trajpred_apply_warnings(trajpred_stream_testing)

trajpred_test(stream_e2e_tests
  SOURCES stream_e2e_test.cc
  LIBS trajpred_stream_testing trajpred_replay_lib trajpred_dataset_builder trajpred_api
  LABELS "asan")
add_dependencies(stream_e2e_tests trajpred-server)

trajpred_test(stream_scale_tests
  SOURCES stream_scale_test.cc
  LIBS trajpred_stream_testing trajpred_stream_core trajpred_api trajpred_client_lib
  LABELS "asan")
add_dependencies(stream_scale_tests trajpred-server)
