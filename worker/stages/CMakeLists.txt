# toda_stages: the logic of one TODA experiment's stages, shared by the
# single-process `toda run` and the service's trainer workers: datasets as
# detector batches, the supervised training loop, evaluation, the TargetMix
# sampler, pseudo-labelling with adversarial gradients, and the AdvMix step.
# LibTorch + toda_augment + toda_model + toda_eval; no gRPC (the service
# calls into it, never the reverse).
#
# Sources are globbed: every worker/stages/*.cpp belongs to this library.
file(GLOB TODA_STAGES_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
if(TODA_STAGES_SOURCES)
  add_library(toda_stages ${TODA_STAGES_SOURCES})
else()
  add_library(toda_stages INTERFACE)
endif()
if(TODA_STAGES_SOURCES)
  target_include_directories(toda_stages PUBLIC "${CMAKE_SOURCE_DIR}")
  target_link_libraries(toda_stages
    PUBLIC toda_model toda_augment toda_eval toda::torch
    PRIVATE toda_warnings)
  toda_use_torch_pch(toda_stages)
else()
  target_link_libraries(toda_stages INTERFACE toda_model toda_augment toda_eval)
endif()
