# Operational tools built beside the libraries.
add_executable(toda-collective-check collective_check.cpp)
target_link_libraries(toda-collective-check PRIVATE toda_worker CLI11::CLI11 toda_warnings)
set_target_properties(toda-collective-check PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
toda_use_torch_pch(toda-collective-check)

# The coordinator alone, without LibTorch (the `toda` binary links it for its
# other commands): toda_client and toda_server, and the build info `toda
# version` prints (the same generated source, written by client/'s target).
set(TODA_BUILD_INFO_SOURCE "${CMAKE_BINARY_DIR}/generated/toda_build_info.cpp")
set_source_files_properties("${TODA_BUILD_INFO_SOURCE}" PROPERTIES GENERATED TRUE)
add_executable(toda-coordinator coordinator_main.cpp "${TODA_BUILD_INFO_SOURCE}")
add_dependencies(toda-coordinator toda_build_info)
target_link_libraries(toda-coordinator PRIVATE toda_client toda_server CLI11::CLI11 spdlog::spdlog toda_warnings)
set_target_properties(toda-coordinator PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
