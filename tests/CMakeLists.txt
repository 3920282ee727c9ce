include(GoogleTest)

# toda_test(name SOURCES ... LIBS ...): one GoogleTest executable per unit.
function(toda_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main toda_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/tests")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST
    PROPERTIES ENVIRONMENT "TODA_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endfunction()

# Test-only service: a tensor echo, to send a tensor to a server and back.
add_library(toda_test_proto toda_test/echo.proto)
target_link_libraries(toda_test_proto PUBLIC toda_proto)
set(_gen "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${_gen}")
target_include_directories(toda_test_proto PUBLIC "${_gen}")
protobuf_generate(TARGET toda_test_proto LANGUAGE cpp
  IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_SOURCE_DIR}/proto" PROTOC_OUT_DIR "${_gen}")
protobuf_generate(TARGET toda_test_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_SOURCE_DIR}/proto" PROTOC_OUT_DIR "${_gen}")

find_package(fmt REQUIRED)
toda_test(header_hygiene_test SOURCES header_hygiene_test.cpp LIBS toda_worker)
target_compile_definitions(header_hygiene_test PRIVATE
  TODA_SYSTEM_PROTOBUF_VERSION="${Protobuf_VERSION}"
  TODA_SYSTEM_FMT_VERSION="${fmt_VERSION}")
target_include_directories(header_hygiene_test SYSTEM PRIVATE "${CMAKE_SOURCE_DIR}/worker/gloo_decls")

toda_test(sample_seed_test SOURCES sample_seed_test.cpp LIBS toda_augment)

# toda_glob_tests(DIRS d... LIBS l... [TORCH_PCH]): one toda_test per
# <d>/*_test.cpp, linked against LIBS, with TODA_SOURCE_DIR defined (the
# fixtures live in the source tree) and the shared LibTorch PCH if asked.
function(toda_glob_tests)
  cmake_parse_arguments(G "TORCH_PCH" "" "DIRS;LIBS" ${ARGN})
  set(_globs "")
  foreach(_dir IN LISTS G_DIRS)
    list(APPEND _globs "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/*_test.cpp")
  endforeach()
  file(GLOB _sources CONFIGURE_DEPENDS ${_globs})
  foreach(_src IN LISTS _sources)
    get_filename_component(_name "${_src}" NAME_WE)
    toda_test(${_name} SOURCES "${_src}" LIBS ${G_LIBS})
    target_compile_definitions(${_name} PRIVATE TODA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    if(G_TORCH_PCH)
      toda_use_torch_pch(${_name})
    endif()
  endforeach()
endfunction()

# The data layer and the augmentations: toda_augment alone (no LibTorch, no gRPC).
toda_glob_tests(DIRS data augment LIBS toda_augment)
# The metrics: toda_eval alone, no LibTorch.
toda_glob_tests(DIRS eval LIBS toda_eval)
# The detector.
toda_glob_tests(DIRS model LIBS toda_model TORCH_PCH)
# The stage logic.
toda_glob_tests(DIRS stages LIBS toda_stages TORCH_PCH)
# The workers: toda_worker (LibTorch, c10d, the data plane) and toda_client
# (child processes); multi-rank tests start the binary again.
toda_glob_tests(DIRS worker LIBS toda_worker toda_client TORCH_PCH)
# The client, no LibTorch. The pipeline's determinism test runs the `toda`
# binary, so it waits for it.
toda_glob_tests(DIRS client LIBS toda_client)
if(TARGET pipeline_determinism_test)
  add_dependencies(pipeline_determinism_test toda)
endif()
# The coordinator: real gRPC on loopback and real SQLite files; toda_client
# for the control CLI (listed first: its commands call into toda_server).
toda_glob_tests(DIRS server LIBS toda_client toda_server ${TODA_YAML_TARGET})
toda_test(rendezvous_test SOURCES rendezvous_test.cpp LIBS toda_server)
toda_test(tensor_codec_test SOURCES tensor_codec_test.cpp LIBS toda_worker)
toda_test(grpc_tensor_test SOURCES grpc_tensor_test.cpp LIBS toda_worker toda_test_proto)
toda_test(point_filter_test SOURCES point_filter_test.cpp LIBS toda_model)
toda_test(collectives_test SOURCES collectives_test.cpp LIBS toda_client toda_server)
add_dependencies(collectives_test toda-collective-check)
foreach(t tensor_codec_test grpc_tensor_test point_filter_test header_hygiene_test)
  toda_use_torch_pch(${t})
endforeach()

# The README's main job, small: two trainer processes over Gloo.
add_test(NAME local_cluster_demo COMMAND "${CMAKE_BINARY_DIR}/bin/toda" demo --trainers 2 --steps 12 --timeout 240)
set_tests_properties(local_cluster_demo PROPERTIES TIMEOUT 300)

# `toda version` names the commit; an unknown command says so, with the
# closest known one.
add_test(NAME cli_basics_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/cli_basics_check.sh" "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli_basics_check PROPERTIES TIMEOUT 60)

# `toda synth` -> native formats -> `toda data info` and the nuScenes devkit.
set(_toda_venv_python "${CMAKE_SOURCE_DIR}/.venv/bin/python")
if(NOT EXISTS "${_toda_venv_python}")
  set(_toda_venv_python "${TODA_PYTHON}")
endif()
add_test(NAME synth_datasets_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/synth_datasets_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}" "${_toda_venv_python}")
set_tests_properties(synth_datasets_check PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)

# A checkpoint written by model/checkpoint loads in Python with torch.load and
# matches torch.optim.AdamW (skips, code 77, where torch is missing).
add_test(NAME checkpoint_load_check
  COMMAND "${_toda_venv_python}" "${CMAKE_CURRENT_SOURCE_DIR}/python/checkpoint_load_check.py"
          "$<TARGET_FILE:checkpoint_test>")
set_tests_properties(checkpoint_load_check PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# A client that is not ours (Python grpcio + reflection + health, from PyPI)
# lists the coordinator's services, sees health SERVING and submits an
# experiment (skips, code 77, where PyPI cannot be reached).
add_test(NAME coordinator_reflection_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/coordinator_reflection_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}" "${_toda_venv_python}"
          "${CMAKE_BINARY_DIR}/python-grpc-venv")
set_tests_properties(coordinator_reflection_check PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)

# `toda eval nuscenes` against the nuScenes devkit's own metric functions.
add_test(NAME nuscenes_eval_devkit_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/nuscenes_eval_devkit_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}" "${_toda_venv_python}")
set_tests_properties(nuscenes_eval_devkit_check PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# `toda train` -> `toda detect` -> `toda eval nuscenes|kitti` and `toda plot
# curve` on tiny generated datasets.
add_test(NAME detect_eval_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/detect_eval_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}" "${_toda_venv_python}")
set_tests_properties(detect_eval_check PROPERTIES TIMEOUT 600)

# The service end to end: `toda up` (1 coordinator, 2 Gloo trainers, 2
# augmenters) takes a tiny experiment through every stage; bit-identical
# ranks after every step; the model against `toda run`.
add_test(NAME local_cluster_experiment_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/local_cluster_experiment_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}" "${_toda_venv_python}")
set_tests_properties(local_cluster_experiment_check PROPERTIES TIMEOUT 600)
# A trainer SIGKILLed mid-stage: `toda up` restarts it and the coordinator's
# next attempt resumes from the registered checkpoint to SUCCEEDED.
add_test(NAME local_cluster_restart_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/local_cluster_restart_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(local_cluster_restart_check PROPERTIES TIMEOUT 600)
# A trainer SIGSTOPped mid-stage: its peer, blocked in an all-reduce, leaves
# it when the coordinator aborts the attempt (not at the collective
# timeout), exits to be started afresh, and the experiment still SUCCEEDED.
add_test(NAME local_cluster_hang_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/local_cluster_hang_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(local_cluster_hang_check PROPERTIES TIMEOUT 600)
# The artifact disk fills mid-stage (a tmpfs in a private mount namespace;
# skips, code 77, where none can be made): the experiment FAILED at once
# with "No space left on device", without a retry, its older checkpoints intact.
add_test(NAME local_cluster_full_disk_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/local_cluster_full_disk_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(local_cluster_full_disk_check PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
# A user cancels an experiment mid-stage: both trainers stop at once (not
# after the sample stream's connect timeout), the checkpoint is kept, and
# the same cluster runs the next experiment to SUCCEEDED.
add_test(NAME local_cluster_cancel_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/local_cluster_cancel_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(local_cluster_cancel_check PROPERTIES TIMEOUT 600)
# The coordinator is SIGKILLed mid-stage and stays down for longer than a
# lease and several checkpoint intervals: the trainers' queued checkpoint
# registrations are delivered after its restart, no worker is LOST, and the
# retry resumes from a step written during the outage.
add_test(NAME coordinator_outage_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/coordinator_outage_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(coordinator_outage_check PROPERTIES TIMEOUT 600)
# Debian's prometheus scrapes every process of a `toda up` cluster and
# promtool checks each /metrics (skips, code 77, without prometheus).
add_test(NAME prometheus_scrape_check
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/prometheus_scrape_check.sh"
          "${CMAKE_BINARY_DIR}/bin/toda" "${CMAKE_SOURCE_DIR}")
set_tests_properties(prometheus_scrape_check PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77)
