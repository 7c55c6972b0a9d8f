# Generic helpers every layer may use: whole-file I/O, bounded gzip inflation, the build's
# version, command lines, the CPUs a container may use.
set(TRAJPRED_GIT_COMMIT "" CACHE STRING
    "Commit to report in --version and provenance when the source is not a git checkout")
set(build_info_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
add_custom_target(trajpred_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DOUT=${build_info_dir}/util/build_info.h -DPROJECT_VERSION=${PROJECT_VERSION}
    -DGIT_COMMIT=${TRAJPRED_GIT_COMMIT} -P ${CMAKE_CURRENT_SOURCE_DIR}/build_info.cmake
  BYPRODUCTS ${build_info_dir}/util/build_info.h
  COMMENT "build info (version, git commit)")

add_library(trajpred_util cpu_limit.cc file_io.cc flags.cc gzip.cc version.cc)
add_dependencies(trajpred_util trajpred_build_info)
target_include_directories(trajpred_util PUBLIC ${PROJECT_SOURCE_DIR}
  PRIVATE ${build_info_dir})
target_link_libraries(trajpred_util
  PUBLIC absl::status absl::statusor absl::strings absl::flags absl::flags_parse
    absl::function_ref
  PRIVATE absl::flags_usage absl::flags_reflection absl::str_format absl::time ZLIB::ZLIB)
trajpred_apply_warnings(trajpred_util)
