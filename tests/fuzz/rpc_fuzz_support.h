// Shared by the RPC request fuzz targets (experiments_request_fuzz,
// workers_request_fuzz): a coordinator core over a scratch SQLite file with a
// known state, the input layout, and the seed writer.
//
// Input: byte 0 picks the RPC (modulo the service's count), the rest is the
// request's serialized bytes. Bytes that do not parse are what the gRPC
// layer answers INVALID_ARGUMENT (proto/call_interceptors.h) and stop here;
// a request that parses goes through the same checks the service runs
// (the Coordinator's methods, access_control.h's ownership rules).
//
// The coordinator is made afresh every kRunsPerCoordinator inputs (its
// database would otherwise grow with every accepted request), each time in
// the same state: a trainer (trainer-0001) and an augmenter (augmenter-0002),
// alice's experiment exp-000001 running TARGETMIX on them (the trainer holds
// its assignment), bob's exp-000002 queued. A crash therefore reproduces from
// its input alone in most cases; rerun with -runs=1 on the artifact.
//
// TODA_FUZZ_VERBOSE=1: print every request's outcome.
// TODA_FUZZ_WRITE_SEEDS=DIR: write the target's seed corpus (valid requests
// against that state) into DIR and exit.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <google/protobuf/message_lite.h>
#include <google/protobuf/stubs/logging.h>
#include <spdlog/spdlog.h>

#include "server/coordinator.h"
#include "server/coordinator_error.h"

namespace toda::fuzz {

constexpr int kRunsPerCoordinator = 512;

inline const char* kFuzzConfig =
    "name: fuzz\n"
    "seed: 3\n"
    "service: {trainers: 1, augmenters: 1}\n";

struct FuzzCluster {
  std::string dir;
  std::unique_ptr<server::Coordinator> coordinator;
  std::string trainer, augmenter;
  std::int64_t trainer_generation = 0, augmenter_generation = 0;
  std::string experiment = "exp-000001", queued = "exp-000002";
  std::string assignment;  // the trainer's TARGETMIX assignment of `experiment`

  FuzzCluster() {
    const char* shm = "/dev/shm";
    std::string base = std::filesystem::is_directory(shm) ? shm : std::filesystem::temp_directory_path().string();
    std::string templ = base + "/toda-rpc-fuzz-XXXXXX";
    if (!mkdtemp(templ.data())) {
      std::perror("mkdtemp");
      std::abort();
    }
    dir = templ;
    std::filesystem::create_directories(dir + "/data");
    server::CoordinatorOptions o;
    o.db_path = dir + "/coordinator.db";
    o.artifact_root = dir + "/artifacts";
    o.heartbeat_interval = std::chrono::milliseconds(60000);
    o.restart_grace = std::chrono::milliseconds(0);
    o.max_config_bytes = 64 << 10;
    // Confined, so that config paths go through config_paths.h's checks
    // (without a config root: the workers' folder is not known here, so
    // relative paths are not resolved and the config need not be complete).
    o.paths.data_roots = {dir + "/data"};
    o.paths.artifact_root = std::filesystem::absolute(o.artifact_root).string();
    coordinator = std::make_unique<server::Coordinator>(o);

    v1::RegisterWorkerRequest t;
    t.set_role(v1::WORKER_ROLE_TRAINER);
    t.set_host("127.0.0.1");
    t.mutable_resources()->set_gpus(1);
    const auto tr = coordinator->register_worker(t);
    trainer = tr.worker_id();
    trainer_generation = tr.generation();
    v1::RegisterWorkerRequest a;
    a.set_role(v1::WORKER_ROLE_AUGMENTER);
    a.set_host("127.0.0.1");
    a.set_data_address("127.0.0.1:7000");
    const auto ar = coordinator->register_worker(a);
    augmenter = ar.worker_id();
    augmenter_generation = ar.generation();
    v1::SubmitExperimentRequest s;
    s.set_config_yaml(kFuzzConfig);
    s.set_idempotency_key("fuzz-1");
    if (coordinator->submit(s, "alice").experiment().id() != experiment) std::abort();
    s.set_idempotency_key("fuzz-2");
    if (coordinator->submit(s, "bob").experiment().id() != queued) std::abort();
    v1::GetAssignmentRequest g;
    g.set_worker_id(trainer);
    g.set_generation(trainer_generation);
    const auto got = coordinator->get_assignment(g, [] { return true; });
    if (!got.has_assignment()) std::abort();
    assignment = got.assignment().assignment_id();
  }
  ~FuzzCluster() {
    coordinator.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

// The cluster for this input (a fresh one every kRunsPerCoordinator inputs).
inline FuzzCluster& cluster_for_input() {
  static std::unique_ptr<FuzzCluster> cluster;
  static int runs = 0;
  if (!cluster || ++runs % kRunsPerCoordinator == 0) {
    cluster.reset();
    cluster = std::make_unique<FuzzCluster>();
  }
  return *cluster;
}

// A refusal the service turns into its status is expected; INTERNAL, or any
// other exception (which handle_rpc logs and answers INTERNAL), is a bug.
// TODA_FUZZ_VERBOSE=1 prints each request's outcome (to see how far a seed
// gets).
template <typename Body>
void expect_clean_outcome(const char* method, Body&& body) {
  static const bool verbose = std::getenv("TODA_FUZZ_VERBOSE") != nullptr;
  try {
    body();
    if (verbose) std::fprintf(stderr, "%s: OK\n", method);
  } catch (const server::CoordinatorError& e) {
    if (verbose) std::fprintf(stderr, "%s: code %d: %s\n", method, static_cast<int>(e.code()), e.what());
    if (e.code() == grpc::StatusCode::INTERNAL) {
      std::fprintf(stderr, "%s: INTERNAL: %s\n", method, e.what());
      std::abort();
    }
  } catch (const std::invalid_argument& e) {
    if (verbose) std::fprintf(stderr, "%s: invalid argument: %s\n", method, e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: unexpected exception (the service answers INTERNAL): %s\n", method, e.what());
    std::abort();
  }
}

// Seed files: the method byte, then the request.
inline void write_seed(const std::string& dir, const std::string& name, std::uint8_t method,
                       const google::protobuf::MessageLite& request) {
  std::filesystem::create_directories(dir);
  std::ofstream out(dir + "/" + name + ".bin", std::ios::binary);
  out.put(static_cast<char>(method));
  out << request.SerializeAsString();
}

inline const char* seeds_dir() { return std::getenv("TODA_FUZZ_WRITE_SEEDS"); }

// The coordinator logs every accepted request (audit lines, state changes):
// at fuzzing rates only errors are worth printing.
// Protobuf's complaints about invalid UTF-8 in string fields (the parse
// then fails, as it does in the service) are dropped the same way.
inline void quiet_logs() {
  spdlog::set_level(spdlog::level::err);
  google::protobuf::SetLogHandler(nullptr);
}

}  // namespace toda::fuzz
