# The container image (deploy/Dockerfile) built with podman and checked through its own client,
# and the kustomize base's Deployment run as a pod by `podman kube play`. Slow (they build the
# binaries inside the image): label "image", left out of the release test preset and run as its
# own CI stage (`ctest --preset image`). One at a time (podman's storage, the image's tag); the
# pod test after the image test, whose image layers its build then reuses.
if(Python3_EXECUTABLE)
  add_test(NAME image_container
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -s -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(image_container PROPERTIES
    LABELS "image" TIMEOUT 2700 RESOURCE_LOCK podman
    ENVIRONMENT "TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

  # Exits 77 without root, podman, catatonit or kubectl. The timeout covers a build with no
  # cached layer (run alone after a source change); after image_container it is a few minutes.
  add_test(NAME image_kube_play
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/kube_play.py)
  set_tests_properties(image_kube_play PROPERTIES
    LABELS "image" TIMEOUT 2700 SKIP_RETURN_CODE 77 RESOURCE_LOCK podman DEPENDS image_container
    ENVIRONMENT "TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
