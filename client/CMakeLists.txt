# toda_client: the `toda` command line. The library holds no LibTorch: every
# client/*.cpp except toda_main.cpp belongs to it (globbed). Commands that run
# the model in-process (training, detection) live in client/with_model/ and are
# compiled into the executable, which links the worker so that one binary can
# also run the local cluster's processes.
file(GLOB TODA_CLIENT_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
list(REMOVE_ITEM TODA_CLIENT_SOURCES
  "${CMAKE_CURRENT_SOURCE_DIR}/toda_main.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/local_cluster.cpp")
add_library(toda_client ${TODA_CLIENT_SOURCES})
target_include_directories(toda_client PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(toda_client
  PUBLIC toda_proto toda_server toda_augment toda_eval CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE OpenSSL::Crypto toda_warnings)

file(GLOB TODA_CLIENT_MODEL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/with_model/*.cpp")
# `toda version`: client/build_info.h, defined by a source written at every
# build (only when the commit or the settings changed: then `toda` relinks).
set(TODA_BUILD_INFO_SOURCE "${CMAKE_BINARY_DIR}/generated/toda_build_info.cpp")
add_custom_target(toda_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUT=${TODA_BUILD_INFO_SOURCE}
          -DVERSION=${PROJECT_VERSION} -DBUILD_TYPE=${CMAKE_BUILD_TYPE}
          "-DCOMPILER=${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
          -DTORCH_VERSION=${TODA_TORCH_VERSION} -DCUDA=${TODA_WITH_CUDA}
          -P ${CMAKE_SOURCE_DIR}/cmake/WriteBuildInfo.cmake
  BYPRODUCTS ${TODA_BUILD_INFO_SOURCE}
  COMMENT "toda build info"
  VERBATIM)
add_executable(toda toda_main.cpp local_cluster.cpp ${TODA_CLIENT_MODEL_SOURCES} ${TODA_BUILD_INFO_SOURCE})
add_dependencies(toda toda_build_info)
target_link_libraries(toda PRIVATE toda_client toda_server toda_worker CLI11::CLI11 toda_warnings)
set_target_properties(toda PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
