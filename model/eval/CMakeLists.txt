# toda_eval: detection metrics (nuScenes detection score, KITTI AP) over the
# data layer's boxes. Plain C++: no LibTorch, no gRPC, so metrics can be
# computed anywhere, including the coordinator. Sources are globbed.
file(GLOB TODA_EVAL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_library(toda_eval ${TODA_EVAL_SOURCES})
target_include_directories(toda_eval PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(toda_eval
  PUBLIC toda_augment nlohmann_json::nlohmann_json
  PRIVATE toda_warnings)
