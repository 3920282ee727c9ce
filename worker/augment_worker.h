// The augmentation worker (`toda worker augmenter`): a CPU-only process, no
// model, that registers with the coordinator as an augmenter with the
// address of its data plane (augmenter_data_plane.h), and for each training
// assignment (TARGETMIX, ADVMIX):
//   1. loads the datasets the stage's sample source reads (the stage
//      logic's loaders; for ADVMIX also the pseudo-label artifact named in
//      the assignment's inputs);
//   2. builds the stage's SampleSource (TargetMix sampler / AdvMix views)
//      and serves the contract batches of its trainer ranks, as their k-th
//      of K augmenters (the coordinator's pairing, server/scheduler.h);
//   3. completes the assignment once every step of its share was sent, or
//      stops when the assignment is aborted.
// Other stages have no samples to stream: it completes them at once.
//
// Batches are pure functions of (step, rank, world size) and the config, so
// any augmenter (or a restarted one) serves the same bytes for the same key.
#pragma once

#include <atomic>
#include <chrono>
#include <string>

namespace toda::worker {

struct AugmentWorkerOptions {
  std::string coordinator = "127.0.0.1:50051";
  std::string host = "127.0.0.1";   // address trainers reach this worker by
  int data_port = 0;                // DataPlane port (0: any free port)
  int metrics_port = -1;            // /metrics: -1 none, 0 any free port
  std::string metrics_host = "127.0.0.1";  // address /metrics binds (0.0.0.0: every interface)
  std::string metrics_token_file;   // scrapes must send this file's bearer token
  // The coordinator's principals file: only `worker` principals may stream
  // (worker/data_plane_access.h). Empty: any caller the transport admits.
  std::string principals_file;
  std::string config_root = "configs/experiments";
  int threads = 1;                  // builders per batch
  int build_ahead = 8;              // batches built beyond the one being sent (a stream block's steps)
  std::int64_t max_chunk_bytes = 4 << 20;
  std::chrono::milliseconds report_interval{2000};
  int max_assignments = 0;          // exit after this many (0: run until stopped)
  const std::atomic<bool>* stop = nullptr;
};

// Runs until *options.stop or max_assignments; returns the exit code.
int run_augment_worker(const AugmentWorkerOptions& options);

}  // namespace toda::worker
