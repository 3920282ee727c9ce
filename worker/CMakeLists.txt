add_subdirectory(stages)

# toda_worker: the trainer (data-parallel training over c10d collectives) and
# the augmentation worker (streams batches over the data plane).
# Sources are globbed: every worker/*.cpp belongs to this library.
file(GLOB TODA_WORKER_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_library(toda_worker ${TODA_WORKER_SOURCES})
target_include_directories(toda_worker PUBLIC "${CMAKE_SOURCE_DIR}")
# Declarations of the Gloo types c10d's ProcessGroupGloo.hpp names; see gloo_decls/gloo/README.md.
target_include_directories(toda_worker SYSTEM PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/gloo_decls")
target_link_libraries(toda_worker
  PUBLIC toda_stages toda_model toda_proto toda_server toda::torch
  PRIVATE toda_warnings)
toda_use_torch_pch(toda_worker)
