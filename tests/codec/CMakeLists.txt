# The wire codecs in-process: scenes and futures (typed and packed), the SceneStream's frames and
# results (typed and packed, both directions).
trajpred_test(scene_codec_tests
  SOURCES scene_codec_test.cc
  LIBS trajpred_api
  LABELS "asan")

trajpred_test(stream_codec_tests
  SOURCES stream_codec_test.cc
  LIBS trajpred_api
  LABELS "asan")
