#include "worker/worker_session.h"

#include <grpcpp/channel.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <stdexcept>

#include "proto/rpc_host.h"
#include "worker/retry_backoff.h"

namespace toda::worker {

namespace {

constexpr std::chrono::milliseconds kCallDeadline{15000};
// How long complete() keeps trying an unreachable coordinator.
constexpr std::chrono::seconds kCompleteRetryWindow{120};

bool lease_error(const grpc::Status& status) {
  return status.error_code() == grpc::StatusCode::FAILED_PRECONDITION ||
         status.error_code() == grpc::StatusCode::NOT_FOUND;
}

std::string describe(const grpc::Status& status) {
  return std::to_string(static_cast<int>(status.error_code())) + " " + status.error_message();
}

}  // namespace

void WorkerSession::note_failure(const grpc::Status& status) {
  // gRPC's own reconnect backoff grows to minutes over a long outage; the
  // callers pace their retries themselves, so each failed call lets the
  // channel try to connect again at once.
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE)
    grpc::experimental::ChannelResetConnectionBackoff(channel_.get());
}

WorkerSession::WorkerSession(const std::string& target, WorkerRegistration registration,
                             std::chrono::milliseconds connect_timeout)
    : target_(target), registration_(std::move(registration)) {
  if (registration_.role == v1::WORKER_ROLE_UNSPECIFIED)
    throw std::invalid_argument("worker session: role must be trainer or augmenter");
  channel_ = rpc::make_channel(target_);
  if (!channel_->WaitForConnected(std::chrono::system_clock::now() + connect_timeout))
    throw std::runtime_error("cannot reach the coordinator at " + target_ + " (waited " +
                             std::to_string(connect_timeout.count()) + " ms)");
  stub_ = v1::Workers::NewStub(channel_);
  register_worker();
  heartbeat_ = std::thread([this] { heartbeat_loop(); });
}

WorkerSession::~WorkerSession() { stop(); }

std::unique_ptr<grpc::ClientContext> WorkerSession::context(std::chrono::milliseconds deadline) const {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + deadline);
  return ctx;
}

void WorkerSession::register_worker() {
  v1::RegisterWorkerRequest request;
  request.set_role(registration_.role);
  request.set_host(registration_.host);
  *request.mutable_resources() = registration_.resources;
  request.set_data_address(registration_.data_address);
  request.set_metrics_address(registration_.metrics_address);
  request.set_store_port(registration_.store_port);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request.set_worker_id(worker_id_);
  }
  v1::RegisterWorkerResponse response;
  const grpc::Status status = stub_->RegisterWorker(context(kCallDeadline).get(), request, &response);
  if (!status.ok())
    throw std::runtime_error("coordinator at " + target_ + " refused the registration: " + describe(status));
  std::lock_guard<std::mutex> lock(mutex_);
  worker_id_ = response.worker_id();
  generation_ = response.generation();
  if (response.heartbeat_interval_ms() > 0)
    heartbeat_interval_ = std::chrono::milliseconds(response.heartbeat_interval_ms());
  lease_lost_ = false;
  spdlog::info("worker: registered as {} (generation {}, heartbeat every {} ms)", worker_id_, generation_,
               heartbeat_interval_.count());
}

void WorkerSession::register_again() { register_worker(); }

grpc::Status WorkerSession::send_logs(v1::SendLogsRequest request, std::chrono::milliseconds deadline) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request.set_worker_id(worker_id_);
    request.set_generation(generation_);
  }
  v1::SendLogsResponse response;
  const grpc::Status status = stub_->SendLogs(context(deadline).get(), request, &response);
  note_failure(status);
  return status;
}

std::string WorkerSession::worker_id() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return worker_id_;
}

std::int64_t WorkerSession::generation() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return generation_;
}

void WorkerSession::lose_lease(const std::string& why) {
  if (!lease_lost_.exchange(true)) spdlog::warn("worker: lease lost ({}); aborting its assignments", why);
}

void WorkerSession::heartbeat_loop() {
  RateLimitedLog failures(std::chrono::seconds(10));
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    wake_.wait_for(lock, heartbeat_interval_, [this] { return stopping_; });
    if (stopping_) break;
    if (lease_lost_) continue;  // nothing to renew until register_again()
    v1::HeartbeatRequest request;
    request.set_worker_id(worker_id_);
    request.set_generation(generation_);
    lock.unlock();
    v1::HeartbeatResponse response;
    const grpc::Status status = stub_->Heartbeat(context(kCallDeadline).get(), request, &response);
    lock.lock();
    if (status.ok()) {
      for (const auto& id : response.abort_assignment_ids()) {
        if (aborted_.insert(id).second) spdlog::warn("worker: coordinator aborted assignment {}", id);
      }
    } else if (lease_error(status)) {
      lock.unlock();
      lose_lease("heartbeat: " + describe(status));
      lock.lock();
    } else {
      note_failure(status);
      if (const auto line = failures.admit("worker: heartbeat failed: " + describe(status))) spdlog::warn("{}", *line);
    }
  }
}

std::optional<v1::Assignment> WorkerSession::next_assignment(std::chrono::milliseconds wait) {
  v1::GetAssignmentRequest request;
  request.set_worker_id(worker_id());
  request.set_generation(generation());
  request.set_wait_ms(wait.count());
  v1::GetAssignmentResponse response;
  const grpc::Status status = stub_->GetAssignment(context(wait + kCallDeadline).get(), request, &response);
  if (lease_error(status)) {
    lose_lease("GetAssignment: " + describe(status));
    throw std::runtime_error("worker: lease lost: " + describe(status));
  }
  if (!status.ok()) {
    note_failure(status);
    throw CoordinatorUnreachable("GetAssignment failed: " + describe(status));
  }
  if (!response.has_assignment()) return std::nullopt;
  return response.assignment();
}

bool WorkerSession::aborted(const std::string& assignment_id) const {
  if (lease_lost_) return true;
  std::lock_guard<std::mutex> lock(mutex_);
  return aborted_.count(assignment_id) > 0;
}

void WorkerSession::queue_artifacts(const std::string& assignment_id, const std::vector<v1::Artifact>& artifacts) {
  if (artifacts.empty()) return;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& queue = outbox_[assignment_id];
  queue.insert(queue.end(), artifacts.begin(), artifacts.end());
}

std::vector<v1::Artifact> WorkerSession::undelivered(const std::string& assignment_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = outbox_.find(assignment_id);
  return it == outbox_.end() ? std::vector<v1::Artifact>{} : it->second;
}

std::size_t WorkerSession::take_outbox(const std::string& assignment_id,
                                       google::protobuf::RepeatedPtrField<v1::Artifact>* out) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = outbox_.find(assignment_id);
  if (it == outbox_.end()) return 0;
  for (const auto& a : it->second) *out->Add() = a;
  return it->second.size();
}

void WorkerSession::delivered(const std::string& assignment_id, std::size_t count) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = outbox_.find(assignment_id);
  if (it == outbox_.end()) return;
  auto& queue = it->second;
  queue.erase(queue.begin(), queue.begin() + static_cast<std::ptrdiff_t>(std::min(count, queue.size())));
  if (queue.empty()) outbox_.erase(it);
}

bool WorkerSession::report_progress(const std::string& assignment_id, const v1::StageProgress& progress,
                                    const std::map<std::string, double>& metrics,
                                    const std::vector<v1::Artifact>& artifacts) {
  queue_artifacts(assignment_id, artifacts);
  if (lease_lost_) return false;
  v1::ReportProgressRequest request;
  request.set_worker_id(worker_id());
  request.set_generation(generation());
  request.set_assignment_id(assignment_id);
  *request.mutable_progress() = progress;
  for (const auto& [name, value] : metrics) (*request.mutable_metrics())[name] = value;
  // Everything queued for it so far, also once the assignment is aborted:
  // the coordinator keeps checkpoints of an ended attempt for the retry.
  const std::size_t sent = take_outbox(assignment_id, request.mutable_artifacts());
  if (aborted(assignment_id) && sent == 0) return false;
  v1::ReportProgressResponse response;
  const grpc::Status status = stub_->ReportProgress(context(kCallDeadline).get(), request, &response);
  if (lease_error(status)) {
    lose_lease("ReportProgress: " + describe(status));
    return false;
  }
  if (status.error_code() == grpc::StatusCode::INVALID_ARGUMENT && sent > 0) {
    // Refused as malformed: sending the same registrations again cannot help.
    spdlog::error("worker: ReportProgress refused, dropping {} artifact registration(s): {}", sent, describe(status));
    delivered(assignment_id, sent);
    return !aborted(assignment_id);
  }
  if (!status.ok()) {
    note_failure(status);
    if (const auto line = report_failures_.admit("worker: ReportProgress failed (" + std::to_string(sent) +
                                                 " artifact registration(s) kept for the next report): " +
                                                 describe(status)))
      spdlog::warn("{}", *line);
    return !aborted(assignment_id);  // transient: keep going, the heartbeat decides about the lease
  }
  delivered(assignment_id, sent);
  if (response.abort()) {
    std::lock_guard<std::mutex> lock(mutex_);
    aborted_.insert(assignment_id);
    return false;
  }
  return !aborted(assignment_id);
}

bool WorkerSession::complete(const std::string& assignment_id, bool success, const std::string& error,
                             bool retryable, const std::vector<v1::Artifact>& artifacts,
                             const std::vector<v1::ResultRow>& results, const v1::StageProfile* profile) {
  if (lease_lost_) return false;
  v1::CompleteAssignmentRequest request;
  request.set_worker_id(worker_id());
  request.set_generation(generation());
  request.set_assignment_id(assignment_id);
  request.set_success(success);
  request.set_error(error);
  request.set_retryable(retryable);
  const std::size_t queued = take_outbox(assignment_id, request.mutable_artifacts());
  for (const auto& a : artifacts) *request.add_artifacts() = a;
  for (const auto& r : results) *request.add_results() = r;
  if (profile) *request.mutable_profile() = *profile;
  v1::CompleteAssignmentResponse response;
  // The outcome and the queued registrations must reach the coordinator: an
  // unreachable one is retried with backoff for a while (it may be
  // restarting), a refusal is final.
  RetryBackoff backoff;
  const auto give_up = std::chrono::steady_clock::now() + kCompleteRetryWindow;
  grpc::Status status;
  while (true) {
    status = stub_->CompleteAssignment(context(kCallDeadline).get(), request, &response);
    const bool unreachable = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                             status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    if (!unreachable || lease_lost_ || std::chrono::steady_clock::now() > give_up) break;
    note_failure(status);
    const auto wait = backoff.failure();
    if (backoff.failures() == 1)
      spdlog::warn("worker: CompleteAssignment({}) failed, retrying for up to {} s: {}", assignment_id,
                   std::chrono::duration_cast<std::chrono::seconds>(kCompleteRetryWindow).count(), describe(status));
    std::unique_lock<std::mutex> lock(mutex_);
    if (wake_.wait_for(lock, wait, [this] { return stopping_; })) break;
  }
  if (!status.ok()) {
    if (lease_error(status)) lose_lease("CompleteAssignment: " + describe(status));
    note_failure(status);
    spdlog::warn("worker: CompleteAssignment({}) failed: {}", assignment_id, describe(status));
    return false;
  }
  delivered(assignment_id, queued);
  return response.accepted();
}

void WorkerSession::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  if (lease_lost_) return;
  v1::DeregisterWorkerRequest request;
  request.set_worker_id(worker_id());
  request.set_generation(generation());
  v1::DeregisterWorkerResponse response;
  const grpc::Status status =
      stub_->DeregisterWorker(context(std::chrono::milliseconds(3000)).get(), request, &response);
  if (!status.ok()) spdlog::warn("worker: deregistration failed: {}", describe(status));
}

void serve_assignments(WorkerSession& session, const std::string& role, const std::function<bool()>& stop,
                       int max_assignments, const std::function<void(const v1::Assignment&)>& handle,
                       const BackoffPolicy& backoff_policy) {
  int done = 0;
  RetryBackoff backoff(backoff_policy);
  RateLimitedLog failures(std::chrono::seconds(10));
  while (!stop()) {
    std::optional<v1::Assignment> assignment;
    try {
      if (session.lease_lost()) session.register_again();
      assignment = session.next_assignment(std::chrono::milliseconds(1000));
      backoff.success();
    } catch (const std::exception& e) {
      const auto wait = backoff.failure();
      if (const auto line = failures.admit(role + ": " + e.what() + " (retrying in " + std::to_string(wait.count()) +
                                           " ms, failure " + std::to_string(backoff.failures()) + ")"))
        spdlog::warn("{}", *line);
      // In slices, so that a stop request ends the wait at once.
      for (auto left = wait; left.count() > 0 && !stop(); left -= std::chrono::milliseconds(50))
        std::this_thread::sleep_for(std::min(left, std::chrono::milliseconds(50)));
      continue;
    }
    if (!assignment) continue;
    handle(*assignment);
    if (max_assignments > 0 && ++done >= max_assignments) break;
  }
}

}  // namespace toda::worker
