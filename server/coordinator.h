// The coordinator's core: experiments move through their stages, stage
// attempts are gang-scheduled onto leased workers, and everything is kept in
// the SQLite store. The gRPC services (experiments_service.h,
// workers_service.h) are thin front-ends over this class.
//
// Guarantees:
// - Every call validates its request first and changes nothing when it
//   throws; each change is one SQLite transaction (state, attempts,
//   assignments, events), so a failed call leaves the store as it was.
// - Every experiment state change goes through next_state
//   (experiment_state.h; a resume through resumed_state) and is logged as an
//   event.
// - A submission is validated in full before it is stored (the stage
//   logic's schema too, check_stage_config), so nothing bad is queued.
// - Every attempt keeps its failure reason; GetExperiment returns them all,
//   and while the current attempt waits for workers, why.
// - resume() puts a FAILED or CANCELLED experiment back in the stage it
//   stopped in, at generation + 1 with fresh attempts; that attempt
//   resumes from the stage's newest verified checkpoint like any retry.
// - A stage attempt is handed to all of its workers at once (scheduler.h).
//   When one of them fails, is lost (no heartbeat for missed_heartbeats
//   intervals) or re-registers, the attempt fails, its other workers are told
//   to stop, and the stage is queued again with generation + 1 (up to the
//   config's max_attempts failures).
// - After a restart on the same database, experiments are where they were;
//   an attempt that was running is failed ("coordinator restarted", not
//   counted against max_attempts) and requeued with generation + 1, and
//   registered workers get a fresh lease, restart_grace longer than usual.
// - Checkpoints a worker reports for an attempt that has ended (it queued
//   them while the coordinator was unreachable) are still registered; a
//   retry resumes from the newest registered checkpoint that exists and
//   verifies, older ones tried in turn (each skipped one is an attempt
//   event naming the file and why).
// Thread-safe: one lock serialises all state; long polls and watches wait
// without holding it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "server/artifact_registry.h"
#include "server/config_paths.h"
#include "server/coordinator_error.h"
#include "server/coordinator_store.h"
#include "server/experiment_state.h"
#include "server/scheduler.h"
#include "toda/v1/experiments.pb.h"
#include "toda/v1/workers.pb.h"

namespace toda::server {

class CoordinatorMetrics;

struct CoordinatorOptions {
  std::string db_path = "toda-coordinator.db";
  std::string artifact_root = "toda-artifacts";
  // Workers heartbeat this often; one that misses `missed_heartbeats`
  // consecutive intervals is LOST.
  std::chrono::milliseconds heartbeat_interval{2000};
  int missed_heartbeats = 3;
  // After a restart every registered worker's first lease is this much
  // longer, so that workers whose channels are still backing off from the
  // outage reconnect before they are declared LOST (the workers reconnect
  // within seconds; see worker_session.h).
  std::chrono::milliseconds restart_grace{30000};
  // Largest experiment config accepted (RESOURCE_EXHAUSTED above it).
  std::size_t max_config_bytes = 1 << 20;
  // At most this many overrides per submission.
  int max_overrides = 256;
  // TCPStore port for a group whose rank 0 trainer offered none and whose
  // host is not this machine (see RegisterWorkerRequest.store_port).
  int fallback_store_port = 29500;
  // Where a config's paths may point (config_paths.h); unconfined without
  // data roots. paths.config_root also lets the submission check read bases
  // and see the files a config names (experiment_config.h, ConfigCheck).
  PathRoots paths;
  // Check every submission against the stage logic's schema
  // (augment/experiment_schema.h) before it is queued.
  bool check_stage_config = true;
  // Worker log lines kept per experiment (the oldest beyond are dropped and
  // counted); a line is cut at kMaxLogLineBytes.
  int max_log_lines_per_experiment = 20000;
  SchedulerOptions scheduler;
};

class Coordinator {
 public:
  // Opens (or creates) the store and recovers what a previous coordinator
  // left. Throws std::runtime_error for an unusable database or artifact root.
  explicit Coordinator(const CoordinatorOptions& options, CoordinatorMetrics* metrics = nullptr);
  ~Coordinator();
  Coordinator(const Coordinator&) = delete;
  Coordinator& operator=(const Coordinator&) = delete;

  // Experiments service. Each throws CoordinatorError (see experiments.proto
  // for the codes).
  // `owner` is the submitting principal (access_control.h); an idempotent
  // repeat must come from the same owner (ALREADY_EXISTS otherwise).
  // `resubmitted_from` names the experiment a resubmission copies.
  v1::SubmitExperimentResponse submit(const v1::SubmitExperimentRequest& request, const std::string& owner = "",
                                      const std::string& resubmitted_from = "");
  v1::Experiment get(const std::string& id);
  v1::ListExperimentsResponse list(const v1::ListExperimentsRequest& request);
  v1::Experiment cancel(const v1::CancelExperimentRequest& request);
  // Continues a FAILED or CANCELLED experiment (experiments.proto,
  // ResumeExperiment); `by` names the caller in the state change.
  v1::Experiment resume(const v1::ResumeExperimentRequest& request, const std::string& by = "");
  v1::GetResultsResponse results(const std::string& id);
  // The operator's toolbox (experiments.proto: RetryExperiment,
  // ResubmitExperiment, DeleteExperiment, ListArtifacts, DownloadArtifact,
  // StreamLogs). Callers check ownership first (access_control.h).
  v1::Experiment retry(const v1::RetryExperimentRequest& request, const std::string& by = "");
  v1::SubmitExperimentResponse resubmit(const v1::ResubmitExperimentRequest& request, const std::string& owner);
  v1::DeleteExperimentResponse remove(const v1::DeleteExperimentRequest& request);
  v1::ListArtifactsResponse list_artifacts(const std::string& id);
  // Calls `sink` with each chunk until the last or until it returns false.
  void download_artifact(const v1::DownloadArtifactRequest& request,
                         const std::function<bool(const v1::ArtifactChunk&)>& sink);
  // Calls `sink` with batches of lines; with request.follow until the
  // experiment is final and settled, `sink` returns false or `stop()`.
  void stream_logs(const v1::StreamLogsRequest& request, const std::function<bool(const v1::LogBatch&)>& sink,
                   const std::function<bool()>& stop);
  // Calls `sink` with the snapshot, then with each event as it is logged,
  // until the experiment is final (after that event), `sink` returns false,
  // or `stop()` returns true (checked a few times a second). Throws
  // CoordinatorError NOT_FOUND, or UNAVAILABLE when the coordinator shuts down.
  void watch(const std::string& id, const std::function<bool(const v1::ExperimentEvent&)>& sink,
             const std::function<bool()>& stop);

  // Workers service.
  v1::RegisterWorkerResponse register_worker(const v1::RegisterWorkerRequest& request);
  v1::HeartbeatResponse heartbeat(const v1::HeartbeatRequest& request);
  // Waits up to request.wait_ms, or until `stop()` returns true.
  v1::GetAssignmentResponse get_assignment(const v1::GetAssignmentRequest& request,
                                           const std::function<bool()>& stop);
  v1::ReportProgressResponse report_progress(const v1::ReportProgressRequest& request);
  v1::CompleteAssignmentResponse complete(const v1::CompleteAssignmentRequest& request);
  void deregister(const v1::DeregisterWorkerRequest& request);
  v1::ListWorkersResponse list_workers(const v1::ListWorkersRequest& request);
  v1::SendLogsResponse send_logs(const v1::SendLogsRequest& request);

  // Longest log line stored, in bytes; longer ones are cut (at a UTF-8
  // boundary) and end in kCutMark.
  static constexpr std::size_t kMaxLogLineBytes = 8192;
  static constexpr const char* kCutMark = " [cut]";

  // Marks every worker whose lease ran out LOST and fails its attempt.
  // Returns how many were lost. A background thread of CoordinatorServer
  // calls it; tests may too.
  int expire_leases();

  // Wakes every long poll and watch; later waits return at once.
  void shutdown();

  const CoordinatorOptions& options() const { return options_; }
  const ArtifactRegistry& artifacts() const { return artifacts_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Lease {
    Clock::time_point deadline;
    std::int64_t last_heartbeat_unix_ms = 0;
  };
  struct ProgressOrigin {
    std::int64_t step = 0;
    Clock::time_point time;
  };

  // Everything below requires mu_.
  ExperimentRow experiment_locked(const std::string& id);
  // The experiment as GetExperiment answers it: its attempts, and while its
  // attempt waits for workers, why.
  v1::Experiment described_locked(const ExperimentRow& row);
  std::string waiting_reason_locked(const ExperimentRow& row);
  WorkerRow leased_worker_locked(const std::string& worker_id, std::int64_t generation);
  AssignmentRow owned_assignment_locked(const WorkerRow& worker, const std::string& assignment_id);
  void renew_lease_locked(const std::string& worker_id);
  std::chrono::milliseconds lease_timeout() const;

  std::int64_t emit_locked(const std::string& experiment_id, v1::ExperimentEvent event);
  void change_state_locked(ExperimentRow& row, Trigger trigger, const std::string& reason);
  void emit_attempt_locked(const AttemptRow& attempt, const std::string& reason,
                           const std::vector<std::string>& workers = {});
  void refresh_worker_state_locked(const std::string& worker_id);
  void abort_live_assignments_locked(const AttemptRow& attempt);
  void stage_succeeded_locked(ExperimentRow& row, AttemptRow& attempt);
  void fail_attempt_locked(ExperimentRow& row, AttemptRow& attempt, const std::string& reason, bool retryable,
                           bool counts_toward_limit);
  void fail_assignment_of_lost_worker_locked(const std::string& worker_id, const std::string& reason);
  std::vector<v1::Artifact> validated_artifacts_locked(const google::protobuf::RepeatedPtrField<v1::Artifact>& in,
                                                       const v1::Assignment& assignment);
  void schedule_locked();
  void start_attempt_locked(const Placement& placement);
  void register_late_checkpoints_locked(const google::protobuf::RepeatedPtrField<v1::Artifact>& in,
                                        const v1::Assignment& assignment);
  // A resume's or retry's change: `attempt` (its stage and generation set)
  // is stored PENDING and becomes the experiment's, which goes to `next`;
  // the state change and the attempt are logged as events. Inside the
  // caller's transaction.
  void requeue_final_locked(ExperimentRow& row, v1::ExperimentState next, AttemptRow& attempt,
                            const std::string& reason, const std::string& note);
  // Before a resume or retry: the earlier failed attempts (of `stage` only,
  // or of every stage) stop counting against max_attempts (they stay in the
  // history). Returns the highest generation among those attempts, -1 if
  // none. Inside the caller's transaction.
  int forgive_failures_locked(const std::vector<AttemptRow>& attempts, std::optional<v1::Stage> stage);
  void publish_gauges_locked();
  void recover_locked();

  CoordinatorOptions options_;
  CoordinatorMetrics* metrics_;
  std::mutex mu_;
  std::condition_variable changed_;
  std::condition_variable logged_;  // a log line was stored
  CoordinatorStore store_;
  ArtifactRegistry artifacts_;
  std::map<std::string, Lease> leases_;
  std::map<std::string, ProgressOrigin> progress_origin_;  // by assignment id
  std::int64_t last_event_seq_ = 0;
  std::int64_t last_log_seq_ = 0;  // bumped by every stored batch of log lines
  bool shutting_down_ = false;
};

}  // namespace toda::server
