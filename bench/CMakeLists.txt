# Benchmarks; results and their commands go in bench/RESULTS.md. Each
# bench/<group>/<name>_bench.cpp is one executable in build/bench/:
#   data/, augment/  linked against toda_augment alone;
#   model/           detector benchmarks, linked against toda_model (bench/peers/
#                    holds the Python NumPy / PyTorch eager peers they compare against);
#   worker/          data-parallel benchmarks (c10d Gloo/NCCL), linked against toda_worker.
function(toda_benches library)
  file(GLOB sources CONFIGURE_DEPENDS ${ARGN})
  foreach(src IN LISTS sources)
    get_filename_component(name "${src}" NAME_WE)
    add_executable(${name} "${src}")
    target_link_libraries(${name} PRIVATE ${library} CLI11::CLI11 toda_warnings)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bench")
    if(NOT library STREQUAL "toda_augment")
      toda_use_torch_pch(${name})
    endif()
  endforeach()
endfunction()

toda_benches(toda_augment "${CMAKE_CURRENT_SOURCE_DIR}/data/*_bench.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/augment/*_bench.cpp")
toda_benches(toda_model "${CMAKE_CURRENT_SOURCE_DIR}/model/*_bench.cpp")
toda_benches(toda_worker "${CMAKE_CURRENT_SOURCE_DIR}/worker/*_bench.cpp")
