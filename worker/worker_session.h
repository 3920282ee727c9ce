// WorkerSession: a trainer's or augmenter's membership in the coordinator's
// worker registry (toda.v1.Workers): registration, the heartbeat thread that
// keeps the lease alive, the assignment long poll, progress reports and
// completion.
//
// Guarantees:
// - The heartbeat thread runs from construction until stop() (or the
//   destructor), at the interval the coordinator asked for; stop() wakes it
//   at once and joins it.
// - An assignment is aborted (aborted(id) turns true, for good) when a
//   heartbeat or progress response says so, or when the coordinator answers
//   FAILED_PRECONDITION / NOT_FOUND (a wrong generation or a lost lease):
//   then every assignment of this session is aborted and lease_lost() is
//   true until register_again() succeeds.
// - Calls have deadlines; an unreachable coordinator at construction throws
//   std::runtime_error naming the address. While it is unreachable later,
//   every failed call lets the channel reconnect at once (instead of gRPC's
//   reconnect backoff, which grows to minutes), so the session is back
//   within seconds of the coordinator's return (about 8 s measured on a
//   loaded machine; the coordinator's restart grace is 30 s).
// - Artifact registrations (checkpoints) are queued per assignment until
//   the coordinator acknowledged them: a failed ReportProgress keeps them
//   for the next report, and complete() sends what is still queued, also
//   for an aborted assignment (the coordinator keeps an ended attempt's
//   checkpoints for its retry). undelivered() tells which are not yet
//   acknowledged (the trainer deletes none of those).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "toda/v1/workers.grpc.pb.h"
#include "worker/retry_backoff.h"

namespace toda::worker {

// A call to the coordinator failed for a reason other than the lease
// (unreachable, deadline): retry after a backoff.
class CoordinatorUnreachable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct WorkerRegistration {
  v1::WorkerRole role = v1::WORKER_ROLE_UNSPECIFIED;
  std::string host = "127.0.0.1";  // address peers reach this worker by
  v1::Resources resources;
  std::string data_address;     // augmenters: "host:port" of their DataPlane service
  std::string metrics_address;  // "host:port" of /metrics, optional
  int store_port = 0;           // trainers: TCPStore port when rank 0 (0: coordinator picks)
};

class WorkerSession {
 public:
  // Registers with the coordinator at `target` ("host:port") and starts the
  // heartbeat thread. Throws std::runtime_error when the coordinator cannot
  // be reached within `connect_timeout` or refuses the registration.
  WorkerSession(const std::string& target, WorkerRegistration registration,
                std::chrono::milliseconds connect_timeout = std::chrono::milliseconds(10000));
  ~WorkerSession();
  WorkerSession(const WorkerSession&) = delete;
  WorkerSession& operator=(const WorkerSession&) = delete;

  std::string worker_id() const;
  std::int64_t generation() const;

  // Long-polls for an assignment for at most `wait` (capped by the
  // coordinator at 60 s); nullopt when none came. Throws on a lost lease
  // (std::runtime_error; call register_again()) and CoordinatorUnreachable
  // when the call failed otherwise.
  std::optional<v1::Assignment> next_assignment(std::chrono::milliseconds wait);

  // Sends progress (and metrics, and `artifacts` with every registration
  // still queued for the assignment). Returns false when the assignment is
  // aborted (by the response or earlier); queued registrations are still
  // sent then, and kept when the call fails.
  bool report_progress(const std::string& assignment_id, const v1::StageProgress& progress,
                       const std::map<std::string, double>& metrics = {},
                       const std::vector<v1::Artifact>& artifacts = {});

  // Queues registrations for the next report or completion of the assignment.
  void queue_artifacts(const std::string& assignment_id, const std::vector<v1::Artifact>& artifacts);
  // The assignment's registrations the coordinator has not acknowledged yet.
  std::vector<v1::Artifact> undelivered(const std::string& assignment_id) const;

  // Ends an assignment, sending the registrations still queued for it. An
  // unreachable coordinator is retried with backoff for up to two minutes
  // (or until stop()). Returns the coordinator's `accepted`; false also when
  // the call failed (the lease was lost: the outcome is void anyway).
  bool complete(const std::string& assignment_id, bool success, const std::string& error, bool retryable,
                const std::vector<v1::Artifact>& artifacts = {}, const std::vector<v1::ResultRow>& results = {},
                const v1::StageProfile* profile = nullptr);

  // Sends log lines of one of this worker's assignments (log_shipper.h),
  // filling in the worker id and generation; the coordinator's answer. A
  // refusal changes nothing about the lease.
  grpc::Status send_logs(v1::SendLogsRequest request, std::chrono::milliseconds deadline);

  bool aborted(const std::string& assignment_id) const;
  bool lease_lost() const { return lease_lost_.load(); }
  // Re-registers under the same worker id (generation + 1).
  void register_again();

  // Stops heartbeating and deregisters (best effort). Idempotent.
  void stop();

 private:
  void register_worker();
  void heartbeat_loop();
  void lose_lease(const std::string& why);
  void note_failure(const grpc::Status& status);
  // Appends the assignment's queue to `out`; how many.
  std::size_t take_outbox(const std::string& assignment_id,
                          google::protobuf::RepeatedPtrField<v1::Artifact>* out) const;
  // The first `count` queued registrations were acknowledged.
  void delivered(const std::string& assignment_id, std::size_t count);
  std::unique_ptr<grpc::ClientContext> context(std::chrono::milliseconds deadline) const;

  std::string target_;
  WorkerRegistration registration_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Workers::Stub> stub_;

  mutable std::mutex mutex_;
  std::string worker_id_;
  std::int64_t generation_ = 0;
  std::chrono::milliseconds heartbeat_interval_{2000};
  std::set<std::string> aborted_;
  std::map<std::string, std::vector<v1::Artifact>> outbox_;  // by assignment id
  RateLimitedLog report_failures_{std::chrono::seconds(10)};
  std::atomic<bool> lease_lost_{false};

  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread heartbeat_;
};

// The worker's main loop: polls for assignments until `stop()` or until
// `max_assignments` (> 0) were handled, registering again after a lost
// lease; a failed poll or registration is retried after an exponential
// backoff with jitter (retry_backoff.h), logged (prefixed by `role`) at most
// once per 10 s with the count of the lines held back.
void serve_assignments(WorkerSession& session, const std::string& role, const std::function<bool()>& stop,
                       int max_assignments, const std::function<void(const v1::Assignment&)>& handle,
                       const BackoffPolicy& backoff = {});

}  // namespace toda::worker
