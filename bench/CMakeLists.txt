# Benchmarks. bench/data/ and bench/augment/<name>_bench.cpp: benchmarks
# linked against toda_augment alone. Results and commands go in bench/RESULTS.md.
file(GLOB _toda_data_benches CONFIGURE_DEPENDS
  "${CMAKE_CURRENT_SOURCE_DIR}/data/*_bench.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/augment/*_bench.cpp")
foreach(_src IN LISTS _toda_data_benches)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE toda_augment toda_warnings)
  set_target_properties(${_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bench")
endforeach()
# bench/model/<name>_bench.cpp: detector benchmarks, linked against toda_model.
# bench/peers/ holds the Python (NumPy / PyTorch eager) peers they compare against.
file(GLOB _toda_model_benches CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/model/*_bench.cpp")
foreach(_src IN LISTS _toda_model_benches)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE toda_model toda_warnings)
  set_target_properties(${_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bench")
  toda_use_torch_pch(${_name})
endforeach()
# bench/worker/<name>_bench.cpp: data-parallel benchmarks (c10d Gloo/NCCL), linked against toda_worker.
file(GLOB _toda_worker_benches CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/worker/*_bench.cpp")
foreach(_src IN LISTS _toda_worker_benches)
  get_filename_component(_name "${_src}" NAME_WE)
  add_executable(${_name} "${_src}")
  target_link_libraries(${_name} PRIVATE toda_worker toda_warnings)
  set_target_properties(${_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bench")
  toda_use_torch_pch(${_name})
endforeach()
