# Traffic distributions from tracks (model/traffic) and the distances between two sets of them.
trajpred_test(traffic_tests
  SOURCES traffic_stats_test.cc
  LIBS trajpred_traffic
  LABELS "asan")
