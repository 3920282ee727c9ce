# toda: Target-Oriented Domain Augmentation for LiDAR 3D detection, as a
# distributed training service.
#
# Library targets, one per top-level folder, and what each may depend on:
#
#   toda_augment  augment/  Eigen, spdlog, yaml-cpp           (no LibTorch, no gRPC)
#   toda_proto    proto/    Protobuf, gRPC                    (generated code only)
#   toda_model    model/    toda_augment, LibTorch, CUDA      (no gRPC)
#   toda_eval     model/eval/ toda_augment                    (metrics: no LibTorch, no gRPC)
#   toda_server   server/   toda_proto, SQLite, prometheus    (no LibTorch)
#   toda_stages   worker/stages/ toda_model, toda_eval        (stage logic; no gRPC)
#   toda_worker   worker/   toda_model, toda_proto, c10d      (trainer + augmenter)
#   toda_client   client/   toda_proto                        (no LibTorch)
#
# tests/cmake/check_dependency_graph.cmake enforces these edges at configure time.
cmake_minimum_required(VERSION 3.25)
project(toda VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(TODA_USE_CCACHE "Compile through ccache when it is installed" ON)
option(TODA_USE_PCH "Precompile the LibTorch headers" ON)
option(TODA_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TODA_BUILD_BENCH "Build the benchmarks in bench/" ON)
# A fuzzing build (scripts/fuzz): clang with -fsanitize=fuzzer, the data
# layer and its fuzz targets only (no LibTorch, no gRPC).
option(TODA_FUZZ "Build only the libFuzzer targets of the data parsers" OFF)
set(TODA_CUDA "AUTO" CACHE STRING "Build the CUDA sources: AUTO (when nvcc and a CUDA LibTorch are found), ON, OFF")
set_property(CACHE TODA_CUDA PROPERTY STRINGS AUTO ON OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(TodaCompiler)

if(TODA_FUZZ)
  include(TodaFuzz)
  return()
endif()

include(TodaDependencies)
include(TodaTorch)
include(TodaCuda)

add_subdirectory(proto)
add_subdirectory(augment)
add_subdirectory(model)
add_subdirectory(server)
add_subdirectory(worker)
add_subdirectory(client)
add_subdirectory(tools)

if(TODA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TODA_BUILD_BENCH)
  add_subdirectory(bench)
endif()

include(TodaDependencyGraph)
toda_check_dependency_graph()

message(STATUS "toda: CUDA ${TODA_WITH_CUDA}, LibTorch ${TODA_TORCH_VERSION} at ${TODA_TORCH_DIR}")
