// The trainer worker (`toda worker trainer`): one process that registers
// with the coordinator as a trainer, and runs each assignment it is given:
//
//   TARGETMIX / ADVMIX  joins its group (Gloo on the CPU, NCCL on a GPU)
//                       at the assignment's rendezvous, reads its samples
//                       from its augmenters (StreamedSampleSource), and
//                       trains its rank with the stage logic, gradients
//                       averaged by GradientBuckets (overlapped with
//                       backward); rank 0 checkpoints into output_dir.
//   PSEUDO_LABEL        rank 0 runs the teacher over the unlabelled scans
//                       and writes the artifact; other ranks have nothing
//                       to do.
//   EVALUATE            rank 0 scores the final model and returns the
//                       results rows.
//
// It reports progress (epoch, step, loss, samples/s, ETA) and metrics at
// most every `report_interval`, serves /metrics (worker_metrics.h), stops an
// assignment when the coordinator aborts it (or its lease is lost), and
// completes every assignment with its artifacts or its error. An abort
// also ends a wait in the rendezvous or in a Gloo collective within 100 ms
// (a stopped peer would hold it until collective_timeout); the worker then
// exits with kExitWedgedGroup.
//
// With check_parameters, after every step each rank hashes its parameters
// (FNV-1a over their bytes), compares with rank 0's hash and fails the
// stage on a mismatch; the hashes are logged to
// <output_dir>/parameter_hashes_rank<r>.jsonl.
#pragma once

#include <atomic>
#include <chrono>
#include <string>

#include "worker/gradient_buckets.h"

namespace toda::worker {

struct TrainerWorkerOptions {
  std::string coordinator = "127.0.0.1:50051";
  std::string host = "127.0.0.1";        // address peers reach this worker by
  int metrics_port = -1;                 // /metrics: -1 none, 0 any free port
  std::string metrics_host = "127.0.0.1";  // address /metrics binds (0.0.0.0: every interface)
  std::string metrics_token_file;        // scrapes must send this file's bearer token
  std::string config_root = "configs/experiments";  // relative paths of configs resolve here
  int cuda_device = 0;                   // the GPU of this worker when the config's device is cuda
  bool check_parameters = false;
  GradientBucketOptions buckets;
  std::chrono::milliseconds report_interval{1000};
  std::chrono::milliseconds collective_timeout{120000};  // rendezvous and collectives (--collective-timeout-s)
  int max_assignments = 0;               // exit after this many (0: run until stopped)
  const std::atomic<bool>* stop = nullptr;  // set (by a signal handler) to leave
};

// The exit status of a trainer whose group wedged: a collective or the
// rendezvous was interrupted by an abort while a peer had stopped answering
// (process_group.h). The worker leaves at once (the coordinator already
// ended the attempt) so that its supervisor starts it afresh. 75 is
// sysexits' EX_TEMPFAIL: try again.
inline constexpr int kExitWedgedGroup = 75;

// Runs until *options.stop or max_assignments; returns the exit code (0 on
// a clean stop, 1 when registration failed); exits with kExitWedgedGroup
// (without returning) after an interrupted collective.
int run_trainer_worker(const TrainerWorkerOptions& options);

// FNV-1a 64 over the bytes of every tensor, in order (CPU copies).
std::uint64_t parameter_hash(const std::vector<at::Tensor>& tensors);

}  // namespace toda::worker
