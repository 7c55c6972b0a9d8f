cmake_minimum_required(VERSION 3.25)
project(trajpred VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TRAJPRED_NATIVE "Optimise for the building machine's CPU (-march=native); off by default so that one binary runs on any x86-64 node" OFF)
option(TRAJPRED_BUILD_TESTS "Build the tests" ON)
option(TRAJPRED_BUILD_BENCH "Build the benchmarks" ON)
option(TRAJPRED_WITH_SERVER "Build the gRPC server and clients" ON)
set(TRAJPRED_SANITIZE "" CACHE STRING "Sanitizers to build with: '', 'address,undefined' or 'thread'")
option(TRAJPRED_FUZZ "Build the libFuzzer targets of tests/fuzz (clang, with TRAJPRED_SANITIZE=address,undefined)" OFF)
set(TRAJPRED_SHARED_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data CACHE PATH
    "Where the shared NGSIM chunk lives, for the tests and benchmarks that read it (the tests skip, saying so, when it is absent)")

# Our own code is warning-free; third-party headers are included as SYSTEM.
# GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics headers when Eigen's
# vectorised tanh is inlined (a known false positive), so that one warning is not an error.
# Clang has no such warning and refuses to be told about it.
set(TRAJPRED_WARNINGS -Wall -Wextra -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND TRAJPRED_WARNINGS -Wno-maybe-uninitialized)
endif()
if(TRAJPRED_NATIVE)
  add_compile_options(-march=native)
endif()
if(TRAJPRED_SANITIZE)
  # Under the sanitizers GCC 12 also reports -Wuninitialized inside those intrinsics headers;
  # the release build keeps the warning as an error for our code.
  list(APPEND TRAJPRED_WARNINGS -Wno-uninitialized)
  # Abseil's flag storage (SequenceLock, inlined into every absl::GetFlag of a Duration) uses
  # atomic_thread_fence, which GCC's -Wtsan reports as unsupported: TSan does not model fences,
  # and Abseil's own TSan builds annotate that path instead. The warning is about Abseil's code.
  if(TRAJPRED_SANITIZE MATCHES "thread")
    list(APPEND TRAJPRED_WARNINGS -Wno-tsan)
  endif()
  add_compile_options(-fsanitize=${TRAJPRED_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TRAJPRED_SANITIZE})
endif()
if(TRAJPRED_FUZZ)
  # Coverage instrumentation for every library; the fuzz targets link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(EXPAT REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
# The reference tests need Debian's python3-torch, which only Debian's interpreter sees (a
# pyenv or venv python3 earlier on PATH would not).
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter)

# Applies the project's warning flags to one of our targets.
function(trajpred_apply_warnings target)
  target_compile_options(${target} PRIVATE ${TRAJPRED_WARNINGS})
endfunction()

add_subdirectory(util)
add_subdirectory(model)
add_subdirectory(train)
if(TRAJPRED_WITH_SERVER)
  add_subdirectory(proto)
  add_subdirectory(server)
  add_subdirectory(client)
endif()
if(TRAJPRED_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(TRAJPRED_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(TRAJPRED_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
