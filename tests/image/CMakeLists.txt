# The container image (deploy/Dockerfile) built with podman and checked through its own client.
# Slow (it builds the binaries inside the image): label "image", left out of the release test
# preset and run as its own CI stage (`ctest --preset image`).
if(Python3_EXECUTABLE)
  add_test(NAME image_container
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -s -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(image_container PROPERTIES
    LABELS "image" TIMEOUT 2700
    ENVIRONMENT "TRAJPRED_SERVER=$<TARGET_FILE:trajpred-server>;TRAJPRED_CLIENT=$<TARGET_FILE:trajpred-client>;TRAJPRED_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
