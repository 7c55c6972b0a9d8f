# Every binary a user runs (bench/, server/, client/, train/, trajpred-soak) answers --help and
# --version, as README.md says. The list is every executable those folders' CMakeLists define,
# so that a new binary is checked without being named here.
# A folder this configuration leaves out (bench/ under the sanitizer presets) has no targets.
get_property(added_top DIRECTORY ${PROJECT_SOURCE_DIR} PROPERTY SUBDIRECTORIES)
get_property(added_tests DIRECTORY ${PROJECT_SOURCE_DIR}/tests PROPERTY SUBDIRECTORIES)
set(user_binaries)
foreach(dir bench server client train tests/soak)
  if("${PROJECT_SOURCE_DIR}/${dir}" IN_LIST added_top OR
     "${PROJECT_SOURCE_DIR}/${dir}" IN_LIST added_tests)
    get_property(targets DIRECTORY ${PROJECT_SOURCE_DIR}/${dir} PROPERTY BUILDSYSTEM_TARGETS)
    foreach(target ${targets})
      get_target_property(type ${target} TYPE)
      get_target_property(links ${target} LINK_LIBRARIES)
      # A GoogleTest binary beside them (tests/soak's rules) answers --help in its own way.
      if(type STREQUAL "EXECUTABLE" AND NOT "GTest::gtest_main" IN_LIST links)
        list(APPEND user_binaries ${target})
      endif()
    endforeach()
  endif()
endforeach()

if(Python3_EXECUTABLE)
  set(binary_args)
  foreach(target ${user_binaries})
    list(APPEND binary_args "${target}=$<TARGET_FILE:${target}>")
  endforeach()
  add_test(NAME binaries_help_version
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/help_version_test.py ${binary_args})
endif()

# bench/run_model_bench.py's progress lines, on the cheapest architecture (it needs Debian's
# python3-torch, as tests/reference does).
if(EXISTS /usr/bin/python3 AND TARGET model_bench)
  add_test(NAME model_bench_driver
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/model_bench_driver_test.py
      --source ${PROJECT_SOURCE_DIR} --bench $<TARGET_FILE:model_bench>)
endif()

# stream_bench --scale answers every vehicle of its synthetic frames (InitParams weights that say
# they were trained with empty slots), packed and typed; the counts are checked, not the times.
if(TARGET stream_bench)
  foreach(wire packed typed)
    add_test(NAME stream_bench_scale_${wire}
      COMMAND stream_bench --scale=40 --scale_frames=3 --repeat=1 --scale_hz=0 --empty_slots
        --scale_wire=${wire}
        --write_model=${CMAKE_CURRENT_BINARY_DIR}/stream_bench_scale_${wire}.safetensors)
    set_tests_properties(stream_bench_scale_${wire} PROPERTIES
      PASS_REGULAR_EXPRESSION "\\| 40 \\| fp32 \\| 40 / 40 \\(3 of 3\\) \\|"
      FAIL_REGULAR_EXPRESSION "stream_bench: ")
  endforeach()
endif()
