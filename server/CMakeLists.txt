# toda_server: the coordinator (experiments, stages, workers, artifacts).
# gRPC, SQLite, prometheus-cpp, yaml-cpp, and toda_augment's file checks
# (a checkpoint's archive before a retry resumes from it); no LibTorch and
# no model code.
add_library(toda_server
  access_control.cpp
  artifact_files.cpp
  artifact_registry.cpp
  config_paths.cpp
  coordinator.cpp
  coordinator_metrics.cpp
  coordinator_server.cpp
  coordinator_store.cpp
  experiment_config.cpp
  experiment_state.cpp
  experiments_service.cpp
  metrics_endpoint.cpp
  principals.cpp
  process_metrics.cpp
  rendezvous.cpp
  scheduler.cpp
  sha256.cpp
  sqlite_db.cpp
  workers_service.cpp)
target_include_directories(toda_server PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(toda_server
  PUBLIC toda_proto prometheus-cpp::core SQLite::SQLite3
  PRIVATE OpenSSL::Crypto toda_augment ${TODA_YAML_TARGET} spdlog::spdlog Threads::Threads toda_warnings)
