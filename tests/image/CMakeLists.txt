# The container image (deploy/Dockerfile) built with podman and checked through its own client,
# and the kustomize base's Deployment run as a pod by `podman kube play`. Slow (the build
# compiles the binaries inside the image): label "image", left out of the release test preset
# and run as its own CI stage (`ctest --preset image`). image_build builds the image once per
# run, as the fixture of both tests (`ctest -R` on either runs it first); one test at a time,
# podman's storage being shared.
set(TRAJPRED_TEST_IMAGE localhost/trajpred-server:test)
set(image_test_env
  "TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR};TRAJPRED_TEST_IMAGE=${TRAJPRED_TEST_IMAGE}")

add_test(NAME image_build
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/build_image.sh ${TRAJPRED_TEST_IMAGE})
set_tests_properties(image_build PROPERTIES
  LABELS "image" TIMEOUT 2400 SKIP_RETURN_CODE 77 RESOURCE_LOCK podman
  FIXTURES_SETUP trajpred_image)

if(Python3_EXECUTABLE)
  add_test(NAME image_container
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -s -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(image_container PROPERTIES
    LABELS "image" TIMEOUT 900 RESOURCE_LOCK podman FIXTURES_REQUIRED trajpred_image
    ENVIRONMENT "${image_test_env}")

  # Exits 77 without root, podman, catatonit or kubectl.
  add_test(NAME image_kube_play
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/kube_play.py)
  set_tests_properties(image_kube_play PROPERTIES
    LABELS "image" TIMEOUT 600 SKIP_RETURN_CODE 77 RESOURCE_LOCK podman
    FIXTURES_REQUIRED trajpred_image ENVIRONMENT "${image_test_env}")
endif()
