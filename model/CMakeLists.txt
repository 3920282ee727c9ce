# toda_model: the detector (CenterPoint-pillar), its targets, losses,
# decoding, training and checkpoints. LibTorch (and CUDA when enabled); no gRPC.
#
# Sources are globbed: every model/*.cpp (and model/*.cu with CUDA) belongs to
# this library. model/eval/ is the separate, torch-free metrics library.
file(GLOB TODA_MODEL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_library(toda_model ${TODA_MODEL_SOURCES})
if(TODA_WITH_CUDA)
  file(GLOB TODA_MODEL_CUDA_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cu")
  target_sources(toda_model PRIVATE ${TODA_MODEL_CUDA_SOURCES})
  set_target_properties(toda_model PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
endif()
target_include_directories(toda_model PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(toda_model
  PUBLIC toda::torch toda_augment toda_eval
  PRIVATE toda_warnings)
toda_use_torch_pch(toda_model)

add_subdirectory(eval)
