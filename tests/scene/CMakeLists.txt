trajpred_test(scene_tests
  SOURCES neighbours_test.cc
  LIBS trajpred_scene
  LABELS "asan")
