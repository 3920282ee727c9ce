#include "server/coordinator.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "server/artifact_files.h"
#include "server/coordinator_metrics.h"
#include "server/experiment_config.h"
#include "server/experiment_state.h"
#include "server/rendezvous.h"

namespace toda::server {

namespace {

using grpc::StatusCode;

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 500;
constexpr std::int64_t kMaxWaitMs = 60000;
constexpr auto kPollSlice = std::chrono::milliseconds(200);
// Log lines per SendLogs call; lines and bytes per StreamLogs message.
constexpr int kMaxLogLinesPerCall = 1000;
constexpr int kLogReadLines = 200;
constexpr std::size_t kLogBatchBytes = 256 << 10;
// A followed log stream ends this long after its experiment became final
// (the workers' last lines arrive within their flush interval).
constexpr std::int64_t kLogSettleMs = 3000;
// Bytes per DownloadArtifact chunk.
constexpr std::size_t kArtifactChunkBytes = 256 << 10;

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

[[noreturn]] void fail(StatusCode code, const std::string& message) { throw CoordinatorError(code, message); }

void require_text(const std::string& what, const std::string& value, std::size_t max_len) {
  if (value.empty()) fail(StatusCode::INVALID_ARGUMENT, what + " is empty");
  if (value.size() > max_len) {
    fail(StatusCode::INVALID_ARGUMENT, what + " is longer than " + std::to_string(max_len) + " characters");
  }
  for (const char c : value) {
    if (static_cast<unsigned char>(c) < 0x20) fail(StatusCode::INVALID_ARGUMENT, what + " has a control character");
  }
}

void require_finite(const std::string& what, double value, bool non_negative) {
  if (!std::isfinite(value)) fail(StatusCode::INVALID_ARGUMENT, what + " is not finite");
  if (non_negative && value < 0) fail(StatusCode::INVALID_ARGUMENT, what + " is negative");
}

void require_metric_name(const std::string& name) {
  require_text("metric name", name, 128);
  for (const char c : name) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '/' || c == '-';
    if (!ok) fail(StatusCode::INVALID_ARGUMENT, "metric name '" + name + "' has a character outside [A-Za-z0-9_./-]");
  }
}

// A worker's stage profile: every figure finite and >= 0, phases named like
// metrics, at most 64 of them.
void require_valid_profile(const v1::StageProfile& p) {
  require_finite("profile.wall_seconds", p.wall_seconds(), true);
  require_finite("profile.samples_per_second", p.samples_per_second(), true);
  if (p.steps() < 0 || p.samples() < 0 || p.gpu_memory_peak_bytes() < 0 || p.rank() < 0 || p.generation() < 0)
    fail(StatusCode::INVALID_ARGUMENT, "profile counts must not be negative");
  if (p.phase_seconds_size() > 64) fail(StatusCode::INVALID_ARGUMENT, "profile has more than 64 phases");
  for (const auto& [name, seconds] : p.phase_seconds()) {
    require_metric_name(name);
    require_finite("profile phase '" + name + "'", seconds, true);
  }
}

// "resumed by alice: node fixed": a resume's or retry's reason.
std::string requeue_reason(std::string what, const std::string& by, const std::string& why) {
  if (!by.empty()) what += " by " + by;
  if (!why.empty()) what += ": " + why;
  return what;
}

std::vector<v1::Stage> plan_stages(const v1::Experiment& e) {
  std::vector<v1::Stage> stages;
  for (const auto& p : e.plan()) stages.push_back(p.stage());
  return stages;
}

StageRequirement requirement_of(const v1::Experiment& e, v1::Stage stage) {
  for (const auto& p : e.plan()) {
    if (p.stage() == stage) return from_proto(p);
  }
  throw CoordinatorError(StatusCode::INTERNAL, "experiment " + e.id() + " has no plan for stage " + stage_name(stage));
}

std::string worker_label(const v1::Assignment& a) {
  return std::string(a.role() == v1::WORKER_ROLE_TRAINER ? "trainer rank " : "augmenter ") +
         std::to_string(a.rank());
}

// A port free on `host` when it is an address of this machine; `fallback`
// otherwise (the coordinator cannot probe another machine's ports).
int store_port_for(const std::string& host, int fallback) {
  try {
    return pick_free_port(host);
  } catch (const std::exception&) {
    return fallback;
  }
}

}  // namespace

Coordinator::Coordinator(const CoordinatorOptions& options, CoordinatorMetrics* metrics)
    : options_(options), metrics_(metrics), store_(options.db_path), artifacts_(options.artifact_root) {
  if (options_.heartbeat_interval.count() <= 0) throw std::invalid_argument("heartbeat interval must be > 0");
  if (options_.missed_heartbeats < 1) throw std::invalid_argument("missed heartbeats must be >= 1");
  std::lock_guard<std::mutex> lock(mu_);
  recover_locked();
  schedule_locked();
  publish_gauges_locked();
}

Coordinator::~Coordinator() { shutdown(); }

void Coordinator::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    shutting_down_ = true;
  }
  changed_.notify_all();
  logged_.notify_all();
}

std::chrono::milliseconds Coordinator::lease_timeout() const {
  return options_.heartbeat_interval * options_.missed_heartbeats;
}

// ---------------------------------------------------------------- recovery

void Coordinator::recover_locked() {
  const auto workers = store_.workers();
  for (const auto& w : workers) {
    if (w.worker.state() == v1::WORKER_STATE_LOST) continue;
    // The workers' channels reconnect with a backoff of their own: the
    // first lease after a restart gives them restart_grace on top.
    leases_[w.worker.worker_id()] = {Clock::now() + lease_timeout() + options_.restart_grace,
                                     w.worker.last_heartbeat_unix_ms()};
  }
  auto active = store_.active_experiments();
  int requeued = 0;
  for (auto& row : active) {
    const auto& e = row.experiment;
    auto attempt = store_.attempt(e.id(), e.current_stage(), e.generation());
    if (attempt && attempt->status == v1::ATTEMPT_STATUS_RUNNING) {
      SqliteTransaction tx(store_.db());
      fail_attempt_locked(row, *attempt, "coordinator restarted while the attempt ran", true, false);
      tx.commit();
      ++requeued;
    }
  }
  last_event_seq_ = 0;
  {
    auto st = store_.db().prepare("SELECT COALESCE(MAX(seq), 0) FROM events");
    if (st.step()) last_event_seq_ = st.int64(0);
  }
  spdlog::info("coordinator: database {} (schema {}): {} active experiment(s), {} attempt(s) requeued, {} worker(s)",
               store_.db().path(), store_.schema_version(), active.size(), requeued, workers.size());
}

// ---------------------------------------------------------------- helpers

ExperimentRow Coordinator::experiment_locked(const std::string& id) {
  require_text("experiment id", id, 128);
  auto row = store_.experiment(id);
  if (!row) fail(StatusCode::NOT_FOUND, "experiment '" + id + "' not found");
  return *row;
}

WorkerRow Coordinator::leased_worker_locked(const std::string& worker_id, std::int64_t generation) {
  require_text("worker id", worker_id, 128);
  auto row = store_.worker(worker_id);
  if (!row) fail(StatusCode::NOT_FOUND, "worker '" + worker_id + "' is not registered");
  if (generation != row->worker.generation()) {
    fail(StatusCode::FAILED_PRECONDITION, "worker '" + worker_id + "': lease generation " +
                                              std::to_string(generation) + " is stale (current is " +
                                              std::to_string(row->worker.generation()) + "); register again");
  }
  if (row->worker.state() == v1::WORKER_STATE_LOST) {
    fail(StatusCode::FAILED_PRECONDITION,
         "worker '" + worker_id + "' is LOST (its lease expired or it deregistered); register again");
  }
  return *row;
}

AssignmentRow Coordinator::owned_assignment_locked(const WorkerRow& worker, const std::string& assignment_id) {
  require_text("assignment id", assignment_id, 512);
  auto a = store_.assignment(assignment_id);
  if (!a) fail(StatusCode::NOT_FOUND, "assignment '" + assignment_id + "' not found");
  if (a->worker_id != worker.worker.worker_id()) {
    fail(StatusCode::FAILED_PRECONDITION,
         "assignment '" + assignment_id + "' belongs to worker '" + a->worker_id + "', not '" +
             worker.worker.worker_id() + "'");
  }
  return *a;
}

void Coordinator::renew_lease_locked(const std::string& worker_id) {
  leases_[worker_id] = {Clock::now() + lease_timeout(), now_ms()};
}

std::int64_t Coordinator::emit_locked(const std::string& experiment_id, v1::ExperimentEvent event) {
  event.set_experiment_id(experiment_id);
  if (event.time_unix_ms() == 0) event.set_time_unix_ms(now_ms());
  const std::int64_t seq = store_.append_event(std::move(event));
  last_event_seq_ = std::max(last_event_seq_, seq);
  return seq;
}

void Coordinator::change_state_locked(ExperimentRow& row, Trigger trigger, const std::string& reason) {
  auto& e = row.experiment;
  const auto next = next_state(e.state(), trigger, plan_stages(e));
  if (!next) {
    fail(StatusCode::FAILED_PRECONDITION, std::string("experiment '") + e.id() + "' cannot take '" +
                                              trigger_name(trigger) + "' in state " + state_name(e.state()));
  }
  const auto from = e.state();
  e.set_state(*next);
  e.set_updated_unix_ms(now_ms());
  if (*next != from) {
    v1::ExperimentEvent ev;
    ev.mutable_state_change()->set_from_state(from);
    ev.mutable_state_change()->set_to_state(*next);
    ev.mutable_state_change()->set_reason(reason);
    emit_locked(e.id(), std::move(ev));
    spdlog::info("coordinator: experiment {} {} -> {} ({})", e.id(), state_name(from), state_name(*next), reason);
  }
}

void Coordinator::emit_attempt_locked(const AttemptRow& attempt, const std::string& reason,
                                      const std::vector<std::string>& workers) {
  v1::ExperimentEvent ev;
  auto* a = ev.mutable_attempt();
  a->set_stage(attempt.stage);
  a->set_generation(attempt.generation);
  a->set_status(attempt.status);
  a->set_reason(reason);
  for (const auto& w : workers) a->add_workers(w);
  emit_locked(attempt.experiment_id, std::move(ev));
}

void Coordinator::refresh_worker_state_locked(const std::string& worker_id) {
  auto row = store_.worker(worker_id);
  if (!row || row->worker.state() == v1::WORKER_STATE_LOST) return;
  const auto unreleased = store_.unreleased_assignments(worker_id);
  auto& w = row->worker;
  if (unreleased.empty()) {
    w.set_state(v1::WORKER_STATE_IDLE);
    w.clear_assignment_id();
    w.clear_experiment_id();
  } else {
    const AssignmentRow* pick = &unreleased.front();
    for (const auto& a : unreleased) {
      if (a.status == AssignmentStatus::kLive) pick = &a;
    }
    w.set_state(v1::WORKER_STATE_BUSY);
    w.set_assignment_id(pick->spec.assignment_id());
    w.set_experiment_id(pick->spec.experiment_id());
  }
  store_.put_worker(*row);
}

void Coordinator::abort_live_assignments_locked(const AttemptRow& attempt) {
  for (auto& a : store_.assignments_of_attempt(attempt.experiment_id, attempt.stage, attempt.generation)) {
    if (a.status != AssignmentStatus::kLive) continue;
    a.status = AssignmentStatus::kAborted;
    store_.put_assignment(a);
    progress_origin_.erase(a.spec.assignment_id());
  }
}

void Coordinator::stage_succeeded_locked(ExperimentRow& row, AttemptRow& attempt) {
  auto& e = row.experiment;
  attempt.status = v1::ATTEMPT_STATUS_SUCCEEDED;
  attempt.ended_unix_ms = now_ms();
  store_.put_attempt(attempt);
  abort_live_assignments_locked(attempt);  // augmenters serve until told to stop
  emit_attempt_locked(attempt, "every trainer rank completed the stage");

  const std::string reason = std::string("stage ") + stage_name(attempt.stage) + " succeeded";
  change_state_locked(row, Trigger::kStageSucceeded, reason);
  if (is_final(e.state())) {
    e.set_attempt_status(v1::ATTEMPT_STATUS_SUCCEEDED);
  } else {
    AttemptRow next;
    next.experiment_id = e.id();
    next.stage = stage_of_state(e.state());
    next.generation = e.retry_generation();  // 0 unless the experiment was retried
    next.status = v1::ATTEMPT_STATUS_PENDING;
    next.created_unix_ms = now_ms();
    store_.put_attempt(next);
    e.set_current_stage(next.stage);
    e.set_generation(next.generation);
    e.set_attempt_status(v1::ATTEMPT_STATUS_PENDING);
    e.clear_progress();
    emit_attempt_locked(next, "waiting for workers");
  }
  store_.put_experiment(row);
}

void Coordinator::fail_attempt_locked(ExperimentRow& row, AttemptRow& attempt, const std::string& reason,
                                      bool retryable, bool counts_toward_limit) {
  auto& e = row.experiment;
  attempt.status = v1::ATTEMPT_STATUS_FAILED;
  attempt.error = reason;
  attempt.counts_toward_limit = counts_toward_limit;
  attempt.ended_unix_ms = now_ms();
  store_.put_attempt(attempt);
  abort_live_assignments_locked(attempt);
  emit_attempt_locked(attempt, reason);
  spdlog::warn("coordinator: experiment {} stage {} g{} failed: {}", e.id(), stage_name(attempt.stage),
               attempt.generation, reason);

  int failures = 0;
  int max_generation = 0;
  for (const auto& a : store_.attempts(e.id())) {
    if (a.stage != attempt.stage) continue;
    max_generation = std::max(max_generation, a.generation);
    if (a.status == v1::ATTEMPT_STATUS_FAILED && a.counts_toward_limit) ++failures;
  }
  if (retryable && failures < row.max_attempts) {
    change_state_locked(row, Trigger::kStageRetried, reason);
    AttemptRow next;
    next.experiment_id = e.id();
    next.stage = attempt.stage;
    next.generation = max_generation + 1;
    next.status = v1::ATTEMPT_STATUS_PENDING;
    next.created_unix_ms = now_ms();
    store_.put_attempt(next);
    e.set_generation(next.generation);
    e.set_attempt_status(v1::ATTEMPT_STATUS_PENDING);
    e.clear_progress();
    e.set_updated_unix_ms(now_ms());
    emit_attempt_locked(next, "requeued after: " + reason);
  } else {
    const std::string why = retryable ? reason + " (" + std::to_string(failures) + " of " +
                                            std::to_string(row.max_attempts) + " attempts failed)"
                                      : reason;
    change_state_locked(row, Trigger::kStageFailed, why);
    e.set_error(why);
    e.set_attempt_status(v1::ATTEMPT_STATUS_FAILED);
  }
  store_.put_experiment(row);
}

void Coordinator::fail_assignment_of_lost_worker_locked(const std::string& worker_id, const std::string& reason) {
  for (auto& a : store_.unreleased_assignments(worker_id)) {
    const bool live = a.status == AssignmentStatus::kLive;
    if (live) a.status = AssignmentStatus::kFailed;
    a.released = true;
    store_.put_assignment(a);
    progress_origin_.erase(a.spec.assignment_id());
    if (!live) continue;
    auto row = store_.experiment(a.spec.experiment_id());
    auto attempt = store_.attempt(a.spec.experiment_id(), a.spec.stage(), a.spec.generation());
    if (row && attempt && attempt->status == v1::ATTEMPT_STATUS_RUNNING) {
      fail_attempt_locked(*row, *attempt, "worker " + worker_id + " (" + worker_label(a.spec) + ") " + reason, true,
                          true);
    }
  }
}

std::vector<v1::Artifact> Coordinator::validated_artifacts_locked(
    const google::protobuf::RepeatedPtrField<v1::Artifact>& in, const v1::Assignment& assignment) {
  std::vector<v1::Artifact> out;
  for (int i = 0; i < in.size(); ++i) {
    v1::Artifact a = in.Get(i);
    const std::string where = "artifacts[" + std::to_string(i) + "]";
    if (a.kind() == v1::ARTIFACT_KIND_UNSPECIFIED || !v1::ArtifactKind_IsValid(a.kind())) {
      fail(StatusCode::INVALID_ARGUMENT, where + ": kind is unspecified");
    }
    if (a.step() < 0) fail(StatusCode::INVALID_ARGUMENT, where + ": step is negative");
    try {
      a.set_uri(artifacts_.normalise_uri(a.uri()));
    } catch (const std::invalid_argument& e) {
      fail(StatusCode::INVALID_ARGUMENT, where + ": " + e.what());
    }
    a.set_stage(assignment.stage());
    a.set_generation(assignment.generation());
    out.push_back(std::move(a));
  }
  return out;
}

void Coordinator::register_late_checkpoints_locked(const google::protobuf::RepeatedPtrField<v1::Artifact>& in,
                                                   const v1::Assignment& assignment) {
  // A step's checkpoint is a valid place to resume from whatever happened to
  // the attempt afterwards (the sample order is the same in every attempt),
  // so the registrations a worker queued while it could not reach the
  // coordinator count even once its attempt is over. Final checkpoints are
  // the outputs of attempts that succeeded only.
  int registered = 0;
  for (const auto& a : validated_artifacts_locked(in, assignment)) {
    if (a.kind() != v1::ARTIFACT_KIND_CHECKPOINT || a.final() || a.step() <= 0) continue;
    store_.add_artifact(assignment.experiment_id(), a, now_ms());
    ++registered;
  }
  if (registered > 0)
    spdlog::info("coordinator: {} registered {} checkpoint(s) of its ended attempt", assignment.assignment_id(),
                 registered);
}

void Coordinator::publish_gauges_locked() {
  if (!metrics_) return;
  metrics_->set_experiments(store_.experiment_counts());
  std::map<std::pair<v1::WorkerRole, v1::WorkerState>, int> counts;
  for (const auto& w : store_.workers()) ++counts[{w.worker.role(), w.worker.state()}];
  metrics_->set_workers(counts);
}

// ---------------------------------------------------------------- scheduling

void Coordinator::schedule_locked() {
  // Workers first: with none idle there is nothing to place, whatever waits.
  std::vector<IdleWorker> idle;
  for (const auto& w : store_.workers()) {
    if (w.worker.state() != v1::WORKER_STATE_IDLE) continue;
    idle.push_back({w.worker.worker_id(), w.worker.role(), w.worker.host(), w.worker.resources().gpus()});
  }
  if (idle.empty()) return;
  std::vector<PendingStage> pending;
  for (const auto& row : store_.pending_experiments()) {
    const auto& e = row.experiment;
    pending.push_back({e.id(), e.generation(), requirement_of(e, e.current_stage())});
  }
  if (pending.empty()) return;
  for (const auto& placement : schedule(pending, idle, options_.scheduler)) {
    try {
      SqliteTransaction tx(store_.db());
      start_attempt_locked(placement);
      tx.commit();
    } catch (const std::exception& e) {
      spdlog::error("coordinator: cannot start {} stage {} g{}: {}", placement.experiment_id,
                    stage_name(placement.stage), placement.generation, e.what());
      SqliteTransaction tx(store_.db());
      auto row = store_.experiment(placement.experiment_id);
      auto attempt = store_.attempt(placement.experiment_id, placement.stage, placement.generation);
      if (row && attempt) {
        fail_attempt_locked(*row, *attempt, std::string("cannot start the stage: ") + e.what(), false, true);
      }
      tx.commit();
    }
  }
}

void Coordinator::start_attempt_locked(const Placement& p) {
  auto row = experiment_locked(p.experiment_id);
  auto& e = row.experiment;
  auto attempt = store_.attempt(p.experiment_id, p.stage, p.generation);
  if (!attempt) throw std::runtime_error("the attempt record is missing");
  const StageRequirement need = requirement_of(e, p.stage);

  // Rendezvous at the rank 0 trainer's host.
  const auto rank0 = store_.worker(p.trainers.front());
  if (!rank0) throw std::runtime_error("worker " + p.trainers.front() + " vanished");
  const std::string& host = rank0->worker.host();
  int port = rank0->store_port;
  if (port == 0) port = store_port_for(host, options_.fallback_store_port);
  v1::Rendezvous rendezvous;
  rendezvous.set_host(host);
  rendezvous.set_port(port);
  rendezvous.set_prefix(group_prefix(e.id(), stage_name(p.stage), p.generation));
  rendezvous.set_world_size(need.trainers);

  // Inputs: earlier stages' successful attempts, and this stage's
  // checkpoints; of this run only (generations from retry_generation on).
  const auto stages = plan_stages(e);
  std::vector<int> succeeded(stages.size(), -1);
  for (const auto& a : store_.attempts(e.id())) {
    if (a.status != v1::ATTEMPT_STATUS_SUCCEEDED || a.generation < e.retry_generation()) continue;
    for (std::size_t i = 0; i < stages.size(); ++i) {
      if (stages[i] == a.stage) succeeded[i] = a.generation;
    }
  }
  std::int64_t start_step = 0;
  const auto resumable = verified_checkpoint_check([&](const v1::Artifact& skipped, const std::string& why) {
    spdlog::warn("coordinator: {} stage {} g{}: not resuming from step {}: {}", e.id(), stage_name(p.stage),
                 p.generation, skipped.step(), why);
    emit_attempt_locked(*attempt, "checkpoint of step " + std::to_string(skipped.step()) + " skipped: " + why);
  });
  auto registered = store_.artifacts(e.id());
  registered.erase(std::remove_if(registered.begin(), registered.end(),
                                  [&](const v1::Artifact& a) { return a.generation() < e.retry_generation(); }),
                   registered.end());
  const auto inputs =
      select_stage_inputs(registered, stages, succeeded, p.stage, p.generation, &start_step, resumable);
  const std::string output_dir = artifacts_.prepare_attempt_dir(e.id(), p.stage, p.generation).string();

  v1::Assignment base;
  base.set_experiment_id(e.id());
  base.set_stage(p.stage);
  base.set_generation(p.generation);
  base.set_config_yaml(e.config_yaml());
  base.set_world_size(need.trainers);
  base.set_augmenters(need.augmenters);
  *base.mutable_rendezvous() = rendezvous;
  for (const auto& in : inputs) *base.add_inputs() = in;
  base.set_output_dir(output_dir);
  base.set_start_step(start_step);
  base.set_end_step(need.steps);
  const std::string id_prefix = rendezvous.prefix();

  const auto pairs = augmenter_pairs(need.trainers, need.augmenters);
  std::vector<std::string> group;
  auto add = [&](const std::string& worker_id, v1::WorkerRole role, int rank) {
    AssignmentRow a;
    a.spec = base;
    a.spec.set_role(role);
    a.spec.set_rank(rank);
    a.spec.set_assignment_id(id_prefix + (role == v1::WORKER_ROLE_TRAINER ? "trainer" : "augmenter") +
                             std::to_string(rank));
    for (const auto& [r, aug] : pairs) {
      if (role == v1::WORKER_ROLE_TRAINER && r == rank) {
        const auto w = store_.worker(p.augmenters[static_cast<std::size_t>(aug)]);
        auto* endpoint = a.spec.add_augmenter_endpoints();
        endpoint->set_worker_id(w->worker.worker_id());
        endpoint->set_data_address(w->worker.data_address());
      }
      if (role == v1::WORKER_ROLE_AUGMENTER && aug == rank) a.spec.add_trainer_ranks(r);
    }
    a.worker_id = worker_id;
    store_.put_assignment(a);
    refresh_worker_state_locked(worker_id);
    group.push_back(worker_id);
  };
  for (std::size_t r = 0; r < p.trainers.size(); ++r) add(p.trainers[r], v1::WORKER_ROLE_TRAINER, static_cast<int>(r));
  for (std::size_t a = 0; a < p.augmenters.size(); ++a) {
    add(p.augmenters[a], v1::WORKER_ROLE_AUGMENTER, static_cast<int>(a));
  }

  attempt->status = v1::ATTEMPT_STATUS_RUNNING;
  attempt->start_step = start_step;
  attempt->started_unix_ms = now_ms();
  attempt->rendezvous = rendezvous;
  store_.put_attempt(*attempt);
  if (e.state() == v1::EXPERIMENT_STATE_QUEUED) {
    change_state_locked(row, Trigger::kStart, std::string("stage ") + stage_name(p.stage) + " scheduled");
  }
  e.set_attempt_status(v1::ATTEMPT_STATUS_RUNNING);
  e.set_updated_unix_ms(now_ms());
  store_.put_experiment(row);
  emit_attempt_locked(*attempt, "scheduled on " + std::to_string(group.size()) + " worker(s), rendezvous " + host +
                                    ":" + std::to_string(port) + " " + rendezvous.prefix(),
                      group);
  spdlog::info("coordinator: {} stage {} g{} -> {} trainer(s), {} augmenter(s), store {}:{} {}", e.id(),
               stage_name(p.stage), p.generation, p.trainers.size(), p.augmenters.size(), host, port,
               rendezvous.prefix());
}

// ---------------------------------------------------------------- experiments

v1::SubmitExperimentResponse Coordinator::submit(const v1::SubmitExperimentRequest& request,
                                                 const std::string& owner, const std::string& resubmitted_from) {
  if (request.config_yaml().size() > options_.max_config_bytes) {
    fail(StatusCode::RESOURCE_EXHAUSTED, "config is " + std::to_string(request.config_yaml().size()) +
                                             " bytes; the limit is " + std::to_string(options_.max_config_bytes));
  }
  if (request.overrides_size() > options_.max_overrides) {
    fail(StatusCode::INVALID_ARGUMENT, "at most " + std::to_string(options_.max_overrides) + " overrides");
  }
  if (!request.name().empty()) require_text("name", request.name(), 200);
  if (!request.idempotency_key().empty()) require_text("idempotency key", request.idempotency_key(), 128);
  const std::vector<std::string> overrides(request.overrides().begin(), request.overrides().end());
  if (!request.config_path().empty()) require_text("config_path", request.config_path(), 4096);
  ExperimentConfig config;
  try {
    config = parse_experiment_config(request.config_yaml(), overrides);
    // Paths first: the schema check below reads the bases a config names.
    check_config_paths(config.effective_yaml, options_.paths);
    if (options_.check_stage_config) {
      ConfigCheck check;
      check.stage_schema = true;
      check.config_root = options_.paths.config_root;
      check.absolute_files = options_.paths.confined();
      if (!request.config_path().empty()) check.document_name = request.config_path();
      parse_experiment_config(request.config_yaml(), overrides, check);
    }
  } catch (const ConfigError& e) {
    fail(StatusCode::INVALID_ARGUMENT, e.what());
  }

  std::unique_lock<std::mutex> lock(mu_);
  v1::SubmitExperimentResponse response;
  if (auto existing = store_.experiment_by_key(request.idempotency_key())) {
    const auto& e = existing->experiment;
    const bool same = existing->submitted_yaml == request.config_yaml() && e.owner() == owner &&
                      std::equal(e.overrides().begin(), e.overrides().end(), overrides.begin(), overrides.end());
    if (!same) {
      fail(StatusCode::ALREADY_EXISTS, "idempotency key '" + request.idempotency_key() + "' was used by experiment " +
                                           e.id() + " with a different config, overrides or owner");
    }
    *response.mutable_experiment() = e;
    response.set_created(false);
    return response;
  }

  ExperimentRow row;
  {
    SqliteTransaction tx(store_.db());
    row.seq = store_.max_experiment_seq() + 1;
    row.submitted_yaml = request.config_yaml();
    row.max_attempts = config.max_attempts;
    char id[32];
    std::snprintf(id, sizeof(id), "exp-%06lld", static_cast<long long>(row.seq));
    auto& e = row.experiment;
    e.set_id(id);
    e.set_name(!request.name().empty() ? request.name() : !config.name.empty() ? config.name : e.id());
    e.set_state(v1::EXPERIMENT_STATE_QUEUED);
    for (const auto& r : config.stages) *e.add_plan() = to_proto(r);
    e.set_current_stage(config.stages.front().stage);
    e.set_generation(0);
    e.set_attempt_status(v1::ATTEMPT_STATUS_PENDING);
    e.set_config_yaml(config.effective_yaml);
    for (const auto& o : overrides) e.add_overrides(o);
    e.set_idempotency_key(request.idempotency_key());
    e.set_owner(owner);
    e.set_resubmitted_from(resubmitted_from);
    e.set_created_unix_ms(now_ms());
    e.set_updated_unix_ms(e.created_unix_ms());
    store_.put_experiment(row);

    AttemptRow attempt;
    attempt.experiment_id = e.id();
    attempt.stage = e.current_stage();
    attempt.created_unix_ms = e.created_unix_ms();
    store_.put_attempt(attempt);

    v1::ExperimentEvent ev;
    ev.mutable_state_change()->set_from_state(v1::EXPERIMENT_STATE_UNSPECIFIED);
    ev.mutable_state_change()->set_to_state(v1::EXPERIMENT_STATE_QUEUED);
    ev.mutable_state_change()->set_reason("submitted");
    emit_locked(e.id(), std::move(ev));
    tx.commit();
  }
  spdlog::info("coordinator: experiment {} '{}' of {} queued ({} stage(s))", row.experiment.id(),
               row.experiment.name(), owner.empty() ? "-" : owner, row.experiment.plan_size());
  schedule_locked();
  publish_gauges_locked();
  *response.mutable_experiment() = store_.experiment(row.experiment.id())->experiment;
  response.set_created(true);
  lock.unlock();
  changed_.notify_all();
  return response;
}

v1::Experiment Coordinator::get(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  return described_locked(experiment_locked(id));
}

v1::Experiment Coordinator::described_locked(const ExperimentRow& row) {
  v1::Experiment e = row.experiment;
  for (const auto& a : store_.attempts(e.id())) {
    auto* out = e.add_attempts();
    out->set_stage(a.stage);
    out->set_generation(a.generation);
    out->set_status(a.status);
    out->set_error(a.error);
    out->set_start_step(a.start_step);
    out->set_created_unix_ms(a.created_unix_ms);
    out->set_started_unix_ms(a.started_unix_ms);
    out->set_ended_unix_ms(a.ended_unix_ms);
  }
  e.set_waiting_reason(waiting_reason_locked(row));
  return e;
}

std::string Coordinator::waiting_reason_locked(const ExperimentRow& row) {
  const auto& e = row.experiment;
  if (is_final(e.state()) || e.attempt_status() != v1::ATTEMPT_STATUS_PENDING) return "";
  StageRequirement need;
  try {
    need = requirement_of(e, e.current_stage());
  } catch (const CoordinatorError&) {
    return "";
  }
  int trainers = 0, idle_trainers = 0, augmenters = 0, idle_augmenters = 0;
  for (const auto& w : store_.workers()) {
    if (w.worker.state() == v1::WORKER_STATE_LOST) continue;
    const bool idle = w.worker.state() == v1::WORKER_STATE_IDLE;
    if (w.worker.role() == v1::WORKER_ROLE_TRAINER && w.worker.resources().gpus() >= need.gpus_per_trainer) {
      ++trainers;
      idle_trainers += idle ? 1 : 0;
    } else if (w.worker.role() == v1::WORKER_ROLE_AUGMENTER) {
      ++augmenters;
      idle_augmenters += idle ? 1 : 0;
    }
  }
  auto count = [](int n, const std::string& what) { return std::to_string(n) + " " + what + (n == 1 ? "" : "s"); };
  std::vector<std::string> short_of;
  if (idle_trainers < need.trainers) {
    std::string t = count(need.trainers, "trainer");
    if (need.gpus_per_trainer > 0) t += " with " + count(need.gpus_per_trainer, "GPU");
    t += ", " + std::to_string(idle_trainers) + " idle";
    if (trainers < need.trainers) t += " of " + std::to_string(trainers) + " registered";
    short_of.push_back(t);
  }
  if (idle_augmenters < need.augmenters) {
    std::string a = count(need.augmenters, "augmenter") + ", " + std::to_string(idle_augmenters) + " idle";
    if (augmenters < need.augmenters) a += " of " + std::to_string(augmenters) + " registered";
    short_of.push_back(a);
  }
  std::string why = "waiting for ";
  if (short_of.empty()) {
    int ahead = 0;
    for (const auto& p : store_.pending_experiments()) {
      if (p.seq < row.seq) ++ahead;
    }
    return ahead > 0 ? "waiting for workers: enough are idle, but " + count(ahead, "earlier experiment") +
                           " waiting for workers come first"
                     : "waiting to be scheduled (enough workers are idle)";
  }
  for (std::size_t i = 0; i < short_of.size(); ++i) why += (i ? "; " : "") + short_of[i];
  return why;
}

v1::ListExperimentsResponse Coordinator::list(const v1::ListExperimentsRequest& request) {
  if (request.page_size() < 0) fail(StatusCode::INVALID_ARGUMENT, "page_size is negative");
  const int page_size = request.page_size() == 0 ? kDefaultPageSize : std::min(request.page_size(), kMaxPageSize);
  std::vector<v1::ExperimentState> states;
  for (const int s : request.states()) {
    if (s == v1::EXPERIMENT_STATE_UNSPECIFIED || !v1::ExperimentState_IsValid(s)) {
      fail(StatusCode::INVALID_ARGUMENT, "states has an unspecified or unknown state (" + std::to_string(s) + ")");
    }
    states.push_back(static_cast<v1::ExperimentState>(s));
  }
  std::int64_t before = 0;
  if (!request.page_token().empty()) {
    const std::string& t = request.page_token();
    const bool digits = t.size() < 19 && std::all_of(t.begin(), t.end(), [](unsigned char c) { return std::isdigit(c); });
    if (!digits || (before = std::stoll(t)) <= 0) {
      fail(StatusCode::INVALID_ARGUMENT, "page_token '" + t + "' is not one this coordinator issued");
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  auto rows = store_.list_experiments(states, before, page_size + 1);
  v1::ListExperimentsResponse response;
  for (int i = 0; i < static_cast<int>(rows.size()) && i < page_size; ++i) {
    auto* e = response.add_experiments();
    *e = rows[static_cast<std::size_t>(i)].experiment;
    e->clear_config_yaml();
  }
  if (static_cast<int>(rows.size()) > page_size) {
    response.set_next_page_token(std::to_string(rows[static_cast<std::size_t>(page_size) - 1].seq));
  }
  return response;
}

v1::Experiment Coordinator::cancel(const v1::CancelExperimentRequest& request) {
  if (request.reason().size() > 1000) fail(StatusCode::INVALID_ARGUMENT, "reason is longer than 1000 characters");
  std::unique_lock<std::mutex> lock(mu_);
  auto row = experiment_locked(request.id());
  auto& e = row.experiment;
  if (is_final(e.state())) {
    fail(StatusCode::FAILED_PRECONDITION,
         "experiment '" + e.id() + "' is already " + state_name(e.state()) + "; only live experiments can be cancelled");
  }
  const std::string reason = request.reason().empty() ? "cancelled" : "cancelled: " + request.reason();
  {
    SqliteTransaction tx(store_.db());
    auto attempt = store_.attempt(e.id(), e.current_stage(), e.generation());
    if (attempt && (attempt->status == v1::ATTEMPT_STATUS_PENDING || attempt->status == v1::ATTEMPT_STATUS_RUNNING)) {
      attempt->status = v1::ATTEMPT_STATUS_CANCELLED;
      attempt->ended_unix_ms = now_ms();
      attempt->error = reason;
      store_.put_attempt(*attempt);
      abort_live_assignments_locked(*attempt);
      emit_attempt_locked(*attempt, reason);
    }
    change_state_locked(row, Trigger::kCancel, reason);
    e.set_attempt_status(v1::ATTEMPT_STATUS_CANCELLED);
    e.set_error(reason);
    store_.put_experiment(row);
    tx.commit();
  }
  publish_gauges_locked();
  lock.unlock();
  changed_.notify_all();
  return e;
}

int Coordinator::forgive_failures_locked(const std::vector<AttemptRow>& attempts, std::optional<v1::Stage> stage) {
  int max_generation = -1;
  for (AttemptRow a : attempts) {
    if (stage && a.stage != *stage) continue;
    max_generation = std::max(max_generation, a.generation);
    if (a.status == v1::ATTEMPT_STATUS_FAILED && a.counts_toward_limit) {
      a.counts_toward_limit = false;
      store_.put_attempt(a);
    }
  }
  return max_generation;
}

void Coordinator::requeue_final_locked(ExperimentRow& row, v1::ExperimentState next, AttemptRow& attempt,
                                       const std::string& reason, const std::string& note) {
  auto& e = row.experiment;
  attempt.experiment_id = e.id();
  attempt.status = v1::ATTEMPT_STATUS_PENDING;
  attempt.created_unix_ms = now_ms();
  store_.put_attempt(attempt);
  const auto from = e.state();
  e.set_state(next);
  e.set_current_stage(attempt.stage);
  e.set_generation(attempt.generation);
  e.set_attempt_status(v1::ATTEMPT_STATUS_PENDING);
  e.clear_error();
  e.clear_progress();
  e.set_updated_unix_ms(now_ms());
  v1::ExperimentEvent ev;
  ev.mutable_state_change()->set_from_state(from);
  ev.mutable_state_change()->set_to_state(next);
  ev.mutable_state_change()->set_reason(reason);
  emit_locked(e.id(), std::move(ev));
  store_.put_experiment(row);
  emit_attempt_locked(attempt, reason + "; waiting for workers (" + note + ")");
  spdlog::info("coordinator: experiment {} {} -> {} ({}), stage {} g{}", e.id(), state_name(from), state_name(next),
               reason, stage_name(attempt.stage), attempt.generation);
}

v1::Experiment Coordinator::resume(const v1::ResumeExperimentRequest& request, const std::string& by) {
  if (request.reason().size() > 1000) fail(StatusCode::INVALID_ARGUMENT, "reason is longer than 1000 characters");
  std::unique_lock<std::mutex> lock(mu_);
  auto row = experiment_locked(request.id());
  auto& e = row.experiment;
  const auto attempts = store_.attempts(e.id());
  const bool started =
      std::any_of(attempts.begin(), attempts.end(), [](const AttemptRow& a) { return a.started_unix_ms > 0; });
  const v1::Stage stage = e.current_stage();
  const auto next = resumed_state(e.state(), started ? stage : v1::STAGE_UNSPECIFIED, plan_stages(e));
  if (!next) {
    fail(StatusCode::FAILED_PRECONDITION, "experiment '" + e.id() + "' is " + state_name(e.state()) +
                                              "; only FAILED or CANCELLED experiments can be resumed");
  }
  const std::string reason = requeue_reason("resumed", by, request.reason());
  AttemptRow next_attempt;
  {
    SqliteTransaction tx(store_.db());
    // The stage gets max_attempts fresh attempts.
    next_attempt.stage = stage;
    next_attempt.generation = forgive_failures_locked(attempts, stage) + 1;
    requeue_final_locked(row, *next, next_attempt, reason, "resumes from the newest valid checkpoint");
    tx.commit();
  }
  schedule_locked();
  publish_gauges_locked();
  auto out = described_locked(*store_.experiment(e.id()));
  lock.unlock();
  changed_.notify_all();
  return out;
}

v1::GetResultsResponse Coordinator::results(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto row = experiment_locked(id);
  v1::GetResultsResponse response;
  response.set_id(id);
  response.set_state(row.experiment.state());
  for (auto& r : store_.results(id)) *response.add_rows() = std::move(r);
  for (auto& p : store_.profiles(id)) *response.add_profiles() = std::move(p);
  return response;
}

v1::Experiment Coordinator::retry(const v1::RetryExperimentRequest& request, const std::string& by) {
  if (request.reason().size() > 1000) fail(StatusCode::INVALID_ARGUMENT, "reason is longer than 1000 characters");
  std::unique_lock<std::mutex> lock(mu_);
  auto row = experiment_locked(request.id());
  auto& e = row.experiment;
  // From a final state only, and back to QUEUED: the first stage again.
  const auto next = resumed_state(e.state(), v1::STAGE_UNSPECIFIED, plan_stages(e));
  if (!next) {
    fail(StatusCode::FAILED_PRECONDITION, "experiment '" + e.id() + "' is " + state_name(e.state()) +
                                              "; only FAILED or CANCELLED experiments can be retried");
  }
  const std::string reason = requeue_reason("retried from the start", by, request.reason());
  AttemptRow first;
  {
    SqliteTransaction tx(store_.db());
    // The new run's attempts come after every earlier one.
    first.stage = e.plan(0).stage();
    first.generation = forgive_failures_locked(store_.attempts(e.id()), std::nullopt) + 1;
    e.set_retry_generation(first.generation);
    requeue_final_locked(row, *next, first, reason, "no earlier checkpoint is used");
    tx.commit();
  }
  schedule_locked();
  publish_gauges_locked();
  auto out = described_locked(*store_.experiment(e.id()));
  lock.unlock();
  changed_.notify_all();
  return out;
}

v1::SubmitExperimentResponse Coordinator::resubmit(const v1::ResubmitExperimentRequest& request,
                                                   const std::string& owner) {
  v1::SubmitExperimentRequest submission;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto row = experiment_locked(request.id());
    submission.set_config_yaml(row.submitted_yaml);
    for (const auto& o : row.experiment.overrides()) submission.add_overrides(o);
    // A name of its own survives; a default one (the id) does not.
    if (!request.name().empty()) {
      submission.set_name(request.name());
    } else if (row.experiment.name() != row.experiment.id()) {
      submission.set_name(row.experiment.name());
    }
  }
  for (const auto& o : request.overrides()) submission.add_overrides(o);
  submission.set_idempotency_key(request.idempotency_key());
  submission.set_config_path("the submitted config of " + request.id());
  return submit(submission, owner, request.id());
}

v1::DeleteExperimentResponse Coordinator::remove(const v1::DeleteExperimentRequest& request) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto row = experiment_locked(request.id());
  const auto& e = row.experiment;
  if (!is_final(e.state())) {
    fail(StatusCode::FAILED_PRECONDITION, "experiment '" + e.id() + "' is " + state_name(e.state()) +
                                              "; only SUCCEEDED, FAILED or CANCELLED experiments can be deleted "
                                              "(cancel it first)");
  }
  if (store_.has_unreleased_assignments(e.id())) {
    fail(StatusCode::FAILED_PRECONDITION, "a worker still holds an assignment of experiment '" + e.id() +
                                              "' (it is stopping); try again in a few seconds");
  }
  const std::filesystem::path folder = artifacts_.root() / e.id();
  const std::filesystem::path aside = set_experiment_folder_aside(folder);
  try {
    SqliteTransaction tx(store_.db());
    store_.delete_experiment(e.id());
    tx.commit();
  } catch (...) {
    std::error_code ec;
    if (!aside.empty()) std::filesystem::rename(aside, folder, ec);
    throw;
  }
  publish_gauges_locked();
  lock.unlock();
  v1::DeleteExperimentResponse response;
  response.set_id(e.id());
  if (!aside.empty()) {
    try {
      const RemovedFiles removed = remove_folder(aside);
      response.set_removed_files(removed.files);
      response.set_removed_bytes(removed.bytes);
    } catch (const std::exception& ex) {
      fail(StatusCode::INTERNAL, "experiment '" + e.id() + "' is deleted, but its artifact folder (moved to '" +
                                     aside.string() + "') could not be removed: " + ex.what());
    }
  }
  spdlog::info("coordinator: experiment {} '{}' deleted ({} files, {} bytes of artifacts)", e.id(), e.name(),
               response.removed_files(), response.removed_bytes());
  return response;
}

v1::ListArtifactsResponse Coordinator::list_artifacts(const std::string& id) {
  std::vector<v1::Artifact> registered;
  {
    std::lock_guard<std::mutex> lock(mu_);
    experiment_locked(id);
    registered = store_.artifacts(id);
  }
  // The folder is read without the lock: a slow shared filesystem must not
  // hold up the other calls.
  const auto folder = artifacts_.root() / id;
  v1::ListArtifactsResponse response;
  response.set_id(id);
  response.set_root(folder.string());
  std::int64_t total = 0;
  for (auto& f : list_experiment_files(folder, registered)) {
    total += f.size_bytes();
    *response.add_files() = std::move(f);
  }
  response.set_total_bytes(total);
  return response;
}

void Coordinator::download_artifact(const v1::DownloadArtifactRequest& request,
                                    const std::function<bool(const v1::ArtifactChunk&)>& sink) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    experiment_locked(request.id());
  }
  std::filesystem::path file;
  try {
    file = resolve_experiment_file(artifacts_.root() / request.id(), request.path());
  } catch (const std::out_of_range& e) {
    fail(StatusCode::NOT_FOUND, std::string(e.what()) + " (experiment " + request.id() + ")");
  }
  std::error_code ec;
  const auto size = static_cast<std::int64_t>(std::filesystem::file_size(file, ec));
  bool first = true, stopped = false;
  std::int64_t sent = 0;
  const std::string digest = read_file_chunks(file, kArtifactChunkBytes, [&](std::int64_t offset, const std::string& bytes) {
    v1::ArtifactChunk chunk;
    chunk.set_offset(offset);
    chunk.set_data(bytes);
    if (first) chunk.set_size_bytes(size);
    first = false;
    sent = offset + static_cast<std::int64_t>(bytes.size());
    stopped = !sink(chunk);
    return !stopped;
  });
  if (stopped) return;
  v1::ArtifactChunk last;
  last.set_offset(sent);
  if (first) last.set_size_bytes(size);
  last.set_last(true);
  last.set_sha256(digest);
  sink(last);
}

namespace {

bool known_log_level(const std::string& level) {
  static const std::set<std::string> levels = {"trace", "debug", "info", "warning", "error", "critical"};
  return levels.count(level) > 0;
}

// `text` cut to `max_bytes` at a UTF-8 boundary, marked as cut.
std::string cut_log_text(const std::string& text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return text;
  std::size_t end = max_bytes - std::char_traits<char>::length(Coordinator::kCutMark);
  while (end > 0 && (static_cast<unsigned char>(text[end]) & 0xC0) == 0x80) --end;
  return text.substr(0, end) + Coordinator::kCutMark;
}

}  // namespace

v1::SendLogsResponse Coordinator::send_logs(const v1::SendLogsRequest& request) {
  if (request.lines_size() > kMaxLogLinesPerCall) {
    fail(StatusCode::INVALID_ARGUMENT, "at most " + std::to_string(kMaxLogLinesPerCall) + " log lines per call, got " +
                                           std::to_string(request.lines_size()));
  }
  if (request.dropped_lines() < 0) fail(StatusCode::INVALID_ARGUMENT, "dropped_lines is negative");
  for (int i = 0; i < request.lines_size(); ++i) {
    const auto& line = request.lines(i);
    if (!known_log_level(line.level())) {
      fail(StatusCode::INVALID_ARGUMENT, "lines[" + std::to_string(i) + "].level '" + line.level() +
                                             "' is not one of trace, debug, info, warning, error, critical");
    }
    if (line.time_unix_ms() < 0) fail(StatusCode::INVALID_ARGUMENT, "lines[" + std::to_string(i) + "].time_unix_ms is negative");
  }
  std::unique_lock<std::mutex> lock(mu_);
  const auto worker = leased_worker_locked(request.worker_id(), request.generation());
  const auto assignment = owned_assignment_locked(worker, request.assignment_id());
  const auto& spec = assignment.spec;
  std::vector<v1::LogLine> lines;
  lines.reserve(static_cast<std::size_t>(request.lines_size()));
  for (const auto& in : request.lines()) {
    v1::LogLine line;
    line.set_time_unix_ms(in.time_unix_ms());
    line.set_level(in.level());
    line.set_text(cut_log_text(in.text(), kMaxLogLineBytes));
    line.set_worker_id(worker.worker.worker_id());
    line.set_role(metric_label(spec.role()));
    line.set_stage(spec.stage());
    line.set_generation(spec.generation());
    line.set_rank(spec.rank());
    lines.push_back(std::move(line));
  }
  std::int64_t capped = 0;
  {
    SqliteTransaction tx(store_.db());
    capped = store_.append_logs(spec.experiment_id(), lines, options_.max_log_lines_per_experiment);
    if (request.dropped_lines() > 0) store_.add_dropped_logs(spec.experiment_id(), request.dropped_lines());
    tx.commit();
  }
  ++last_log_seq_;
  if (metrics_) metrics_->count_log_lines(static_cast<std::int64_t>(lines.size()), capped, request.dropped_lines());
  lock.unlock();
  logged_.notify_all();
  v1::SendLogsResponse response;
  response.set_accepted(request.lines_size());
  return response;
}

void Coordinator::stream_logs(const v1::StreamLogsRequest& request,
                              const std::function<bool(const v1::LogBatch&)>& sink,
                              const std::function<bool()>& stop) {
  if (!v1::Stage_IsValid(request.stage())) {
    fail(StatusCode::INVALID_ARGUMENT, "stage " + std::to_string(request.stage()) + " is not a stage");
  }
  if (request.has_rank() && request.rank() < 0) fail(StatusCode::INVALID_ARGUMENT, "rank is negative");
  if (request.tail() < 0) fail(StatusCode::INVALID_ARGUMENT, "tail is negative");
  const std::string& id = request.id();
  const int rank = request.has_rank() ? request.rank() : -1;
  std::unique_lock<std::mutex> lock(mu_);
  experiment_locked(id);
  std::int64_t last = request.tail() > 0 ? store_.log_tail_start(id, request.stage(), rank, request.tail()) : 0;
  bool sent_any = false;
  while (true) {
    if (shutting_down_) fail(StatusCode::UNAVAILABLE, "the coordinator is shutting down");
    auto lines = store_.logs_after(id, last, request.stage(), rank, kLogReadLines);
    const std::int64_t dropped = store_.dropped_logs(id);
    const auto row = store_.experiment(id);
    const bool settled = !row || (is_final(row->experiment.state()) &&
                                  now_ms() - row->experiment.updated_unix_ms() >= kLogSettleMs);
    const std::int64_t seen = last_log_seq_;
    lock.unlock();
    v1::LogBatch batch;
    batch.set_dropped_lines(dropped);
    std::size_t bytes = 0;
    for (auto& line : lines) {
      last = line.sequence();
      bytes += line.text().size() + 64;
      *batch.add_lines() = std::move(line);
      if (bytes >= kLogBatchBytes) {
        if (!sink(batch)) return;
        batch.clear_lines();
        bytes = 0;
        sent_any = true;
      }
    }
    if (batch.lines_size() > 0 || !sent_any) {
      if (!sink(batch)) return;
      sent_any = true;
    }
    const bool more = static_cast<int>(lines.size()) == kLogReadLines;
    if (!more && (!request.follow() || settled || (stop && stop()))) return;
    lock.lock();
    if (!more) logged_.wait_for(lock, kPollSlice, [&] { return shutting_down_ || last_log_seq_ != seen; });
  }
}

void Coordinator::watch(const std::string& id, const std::function<bool(const v1::ExperimentEvent&)>& sink,
                        const std::function<bool()>& stop) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto row = experiment_locked(id);
  std::int64_t last = store_.last_event_seq(id);
  std::int64_t seen_global = last_event_seq_;
  v1::ExperimentEvent snapshot;
  snapshot.set_sequence(last);
  snapshot.set_time_unix_ms(now_ms());
  snapshot.set_experiment_id(id);
  *snapshot.mutable_snapshot() = described_locked(row);
  lock.unlock();
  if (!sink(snapshot) || is_final(row.experiment.state())) return;

  while (true) {
    lock.lock();
    changed_.wait_for(lock, kPollSlice, [&] { return shutting_down_ || last_event_seq_ > seen_global; });
    if (shutting_down_) fail(StatusCode::UNAVAILABLE, "the coordinator is shutting down");
    seen_global = last_event_seq_;
    const auto events = store_.events_after(id, last, 256);
    lock.unlock();
    for (const auto& ev : events) {
      if (!sink(ev)) return;
      last = ev.sequence();
      if (ev.has_state_change() && is_final(ev.state_change().to_state())) return;
    }
    if (events.size() == 256) continue;  // more to read before waiting
    if (stop && stop()) return;
  }
}

// ---------------------------------------------------------------- workers

v1::RegisterWorkerResponse Coordinator::register_worker(const v1::RegisterWorkerRequest& request) {
  if (request.role() != v1::WORKER_ROLE_TRAINER && request.role() != v1::WORKER_ROLE_AUGMENTER) {
    fail(StatusCode::INVALID_ARGUMENT, "role must be TRAINER or AUGMENTER");
  }
  require_text("host", request.host(), 255);
  if (request.host().find_first_of(" /") != std::string::npos) {
    fail(StatusCode::INVALID_ARGUMENT, "host '" + request.host() + "' has a space or '/'");
  }
  if (request.resources().gpus() < 0 || request.resources().cpus() < 0 || request.resources().memory_bytes() < 0) {
    fail(StatusCode::INVALID_ARGUMENT, "resources must not be negative");
  }
  if (request.role() == v1::WORKER_ROLE_AUGMENTER) {
    require_text("data_address", request.data_address(), 300);
    const auto colon = request.data_address().rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == request.data_address().size()) {
      fail(StatusCode::INVALID_ARGUMENT, "data_address '" + request.data_address() + "' is not host:port");
    }
  }
  if (request.store_port() < 0 || request.store_port() > 65535) {
    fail(StatusCode::INVALID_ARGUMENT, "store_port must be in [0, 65535]");
  }
  if (request.metrics_address().size() > 300) fail(StatusCode::INVALID_ARGUMENT, "metrics_address is too long");

  std::unique_lock<std::mutex> lock(mu_);
  WorkerRow row;
  {
    SqliteTransaction tx(store_.db());
    if (!request.worker_id().empty()) {
      auto existing = store_.worker(request.worker_id());
      if (!existing) fail(StatusCode::NOT_FOUND, "worker '" + request.worker_id() + "' was never registered");
      if (existing->worker.role() != request.role()) {
        fail(StatusCode::INVALID_ARGUMENT, "worker '" + request.worker_id() + "' registered with another role");
      }
      fail_assignment_of_lost_worker_locked(request.worker_id(), "registered again");
      row = *store_.worker(request.worker_id());
      row.worker.set_generation(row.worker.generation() + 1);
    } else {
      row.seq = store_.max_worker_seq() + 1;
      char id[32];
      std::snprintf(id, sizeof(id), "%s-%04lld", request.role() == v1::WORKER_ROLE_TRAINER ? "trainer" : "augmenter",
                    static_cast<long long>(row.seq));
      row.worker.set_worker_id(id);
      row.worker.set_generation(0);
    }
    auto& w = row.worker;
    w.set_role(request.role());
    w.set_host(request.host());
    *w.mutable_resources() = request.resources();
    w.set_state(v1::WORKER_STATE_IDLE);
    w.clear_assignment_id();
    w.clear_experiment_id();
    w.set_data_address(request.data_address());
    w.set_metrics_address(request.metrics_address());
    w.set_registered_unix_ms(now_ms());
    w.set_last_heartbeat_unix_ms(w.registered_unix_ms());
    row.store_port = request.store_port();
    store_.put_worker(row);
    tx.commit();
  }
  renew_lease_locked(row.worker.worker_id());
  spdlog::info("coordinator: worker {} g{} registered ({} on {}, {} GPU(s))", row.worker.worker_id(),
               row.worker.generation(), metric_label(request.role()), request.host(), request.resources().gpus());
  schedule_locked();
  publish_gauges_locked();
  lock.unlock();
  changed_.notify_all();

  v1::RegisterWorkerResponse response;
  response.set_worker_id(row.worker.worker_id());
  response.set_generation(row.worker.generation());
  response.set_heartbeat_interval_ms(options_.heartbeat_interval.count());
  response.set_missed_heartbeats(options_.missed_heartbeats);
  return response;
}

v1::HeartbeatResponse Coordinator::heartbeat(const v1::HeartbeatRequest& request) {
  std::lock_guard<std::mutex> lock(mu_);
  leased_worker_locked(request.worker_id(), request.generation());
  renew_lease_locked(request.worker_id());
  v1::HeartbeatResponse response;
  for (const auto& a : store_.unreleased_assignments(request.worker_id())) {
    if (a.status == AssignmentStatus::kAborted) response.add_abort_assignment_ids(a.spec.assignment_id());
  }
  return response;
}

v1::GetAssignmentResponse Coordinator::get_assignment(const v1::GetAssignmentRequest& request,
                                                      const std::function<bool()>& stop) {
  if (request.wait_ms() < 0) fail(StatusCode::INVALID_ARGUMENT, "wait_ms is negative");
  const auto deadline = Clock::now() + std::chrono::milliseconds(std::min(request.wait_ms(), kMaxWaitMs));
  std::unique_lock<std::mutex> lock(mu_);
  leased_worker_locked(request.worker_id(), request.generation());
  v1::GetAssignmentResponse response;
  while (true) {
    // Still ours? (It may have been declared lost while we waited.)
    leased_worker_locked(request.worker_id(), request.generation());
    renew_lease_locked(request.worker_id());
    bool released = false;
    for (auto& a : store_.unreleased_assignments(request.worker_id())) {
      if (a.status == AssignmentStatus::kLive) {
        *response.mutable_assignment() = a.spec;
        return response;
      }
      a.released = true;  // asking for work acknowledges an abort
      store_.put_assignment(a);
      released = true;
    }
    if (released) {
      refresh_worker_state_locked(request.worker_id());
      schedule_locked();
      publish_gauges_locked();
      lock.unlock();
      changed_.notify_all();
      lock.lock();
      continue;
    }
    if (shutting_down_ || Clock::now() >= deadline || (stop && stop())) return response;
    changed_.wait_until(lock, std::min(deadline, Clock::now() + kPollSlice));
  }
}

v1::ReportProgressResponse Coordinator::report_progress(const v1::ReportProgressRequest& request) {
  const auto& p = request.progress();
  if (p.epoch() < 0 || p.total_epochs() < 0 || p.step() < 0 || p.total_steps() < 0) {
    fail(StatusCode::INVALID_ARGUMENT, "progress epoch and step counts must not be negative");
  }
  require_finite("progress.loss", p.loss(), false);
  require_finite("progress.samples_per_second", p.samples_per_second(), true);
  require_finite("progress.eta_seconds", p.eta_seconds(), false);
  for (const auto& [name, value] : request.metrics()) {
    require_metric_name(name);
    require_finite("metric '" + name + "'", value, false);
  }
  std::unique_lock<std::mutex> lock(mu_);
  const auto worker = leased_worker_locked(request.worker_id(), request.generation());
  renew_lease_locked(request.worker_id());
  const auto assignment = owned_assignment_locked(worker, request.assignment_id());
  v1::ReportProgressResponse response;
  if (assignment.status != AssignmentStatus::kLive) {
    register_late_checkpoints_locked(request.artifacts(), assignment.spec);
    response.set_abort(true);
    return response;
  }
  const auto artifacts = validated_artifacts_locked(request.artifacts(), assignment.spec);
  const auto& spec = assignment.spec;
  {
    SqliteTransaction tx(store_.db());
    for (const auto& a : artifacts) store_.add_artifact(spec.experiment_id(), a, now_ms());
    if (spec.role() == v1::WORKER_ROLE_TRAINER && spec.rank() == 0) {
      auto row = experiment_locked(spec.experiment_id());
      v1::StageProgress progress = p;
      progress.set_stage(spec.stage());
      progress.set_generation(spec.generation());
      progress.set_time_unix_ms(now_ms());
      // Fill in the ETA from the step rate since the first report, when the
      // worker did not give one.
      const auto now = Clock::now();
      auto origin = progress_origin_.find(spec.assignment_id());
      if (origin == progress_origin_.end()) {
        origin = progress_origin_.emplace(spec.assignment_id(), ProgressOrigin{p.step(), now}).first;
      }
      if (p.eta_seconds() < 0 && p.total_steps() > p.step() && p.step() > origin->second.step) {
        const double elapsed = std::chrono::duration<double>(now - origin->second.time).count();
        const double rate = static_cast<double>(p.step() - origin->second.step) / elapsed;
        if (rate > 0) progress.set_eta_seconds(static_cast<double>(p.total_steps() - p.step()) / rate);
      }
      *row.experiment.mutable_progress() = progress;
      store_.put_experiment(row);
      v1::ExperimentEvent ev;
      *ev.mutable_progress() = progress;
      emit_locked(spec.experiment_id(), std::move(ev));
    }
    if (!request.metrics().empty()) {
      v1::ExperimentEvent ev;
      ev.mutable_metrics()->set_stage(spec.stage());
      ev.mutable_metrics()->set_step(p.step());
      *ev.mutable_metrics()->mutable_values() = request.metrics();
      emit_locked(spec.experiment_id(), std::move(ev));
    }
    tx.commit();
  }
  lock.unlock();
  changed_.notify_all();
  return response;
}

v1::CompleteAssignmentResponse Coordinator::complete(const v1::CompleteAssignmentRequest& request) {
  if (request.error().size() > 4000) fail(StatusCode::INVALID_ARGUMENT, "error is longer than 4000 characters");
  for (int i = 0; i < request.results_size(); ++i) {
    const auto& r = request.results(i);
    const std::string where = "results[" + std::to_string(i) + "]";
    require_text(where + ".run", r.run(), 200);
    require_finite(where + ".ap", r.ap(), true);
    if (r.has_nds()) require_finite(where + ".nds", r.nds(), true);
    if (r.has_closed_gap()) require_finite(where + ".closed_gap", r.closed_gap(), false);
    for (const auto& [name, value] : r.metrics()) {
      require_metric_name(name);
      require_finite(where + ".metrics['" + name + "']", value, false);
    }
  }
  if (request.has_profile()) require_valid_profile(request.profile());
  std::unique_lock<std::mutex> lock(mu_);
  const auto worker = leased_worker_locked(request.worker_id(), request.generation());
  renew_lease_locked(request.worker_id());
  auto assignment = owned_assignment_locked(worker, request.assignment_id());
  v1::CompleteAssignmentResponse response;
  if (assignment.released) {
    response.set_accepted(false);
    return response;
  }
  if (assignment.status != AssignmentStatus::kLive) {
    SqliteTransaction tx(store_.db());
    register_late_checkpoints_locked(request.artifacts(), assignment.spec);
    assignment.released = true;
    store_.put_assignment(assignment);
    refresh_worker_state_locked(request.worker_id());
    tx.commit();
    response.set_accepted(false);
  } else {
    const auto artifacts = validated_artifacts_locked(request.artifacts(), assignment.spec);
    const auto& spec = assignment.spec;
    SqliteTransaction tx(store_.db());
    for (const auto& a : artifacts) store_.add_artifact(spec.experiment_id(), a, now_ms());
    for (const auto& r : request.results()) store_.append_result(spec.experiment_id(), r);
    if (request.success() && request.has_profile()) {
      // The assignment, not the worker, says which stage, attempt and rank.
      v1::StageProfile profile = request.profile();
      profile.set_stage(spec.stage());
      profile.set_generation(spec.generation());
      profile.set_rank(spec.rank());
      store_.append_profile(spec.experiment_id(), profile);
    }
    assignment.status = request.success() ? AssignmentStatus::kSucceeded : AssignmentStatus::kFailed;
    assignment.released = true;
    store_.put_assignment(assignment);
    progress_origin_.erase(spec.assignment_id());
    refresh_worker_state_locked(request.worker_id());
    auto row = experiment_locked(spec.experiment_id());
    auto attempt = store_.attempt(spec.experiment_id(), spec.stage(), spec.generation());
    if (!attempt) throw std::runtime_error("attempt record of " + spec.assignment_id() + " is missing");
    if (!request.success()) {
      const std::string why = request.error().empty() ? "no reason given" : request.error();
      fail_attempt_locked(row, *attempt, "worker " + request.worker_id() + " (" + worker_label(spec) + ") failed: " + why,
                          request.retryable(), true);
    } else {
      bool all_trainers_done = true;
      for (const auto& a : store_.assignments_of_attempt(spec.experiment_id(), spec.stage(), spec.generation())) {
        if (a.spec.role() == v1::WORKER_ROLE_TRAINER && a.status != AssignmentStatus::kSucceeded) {
          all_trainers_done = false;
        }
      }
      if (all_trainers_done) stage_succeeded_locked(row, *attempt);
    }
    tx.commit();
    response.set_accepted(true);
  }
  schedule_locked();
  publish_gauges_locked();
  lock.unlock();
  changed_.notify_all();
  return response;
}

void Coordinator::deregister(const v1::DeregisterWorkerRequest& request) {
  std::unique_lock<std::mutex> lock(mu_);
  auto worker = leased_worker_locked(request.worker_id(), request.generation());
  {
    SqliteTransaction tx(store_.db());
    fail_assignment_of_lost_worker_locked(request.worker_id(), "deregistered");
    worker = *store_.worker(request.worker_id());
    worker.worker.set_state(v1::WORKER_STATE_LOST);
    worker.worker.clear_assignment_id();
    worker.worker.clear_experiment_id();
    store_.put_worker(worker);
    tx.commit();
  }
  leases_.erase(request.worker_id());
  spdlog::info("coordinator: worker {} deregistered", request.worker_id());
  schedule_locked();
  publish_gauges_locked();
  lock.unlock();
  changed_.notify_all();
}

v1::ListWorkersResponse Coordinator::list_workers(const v1::ListWorkersRequest& request) {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<v1::Worker> workers;
  for (auto& row : store_.workers()) {
    if (!request.include_lost() && row.worker.state() == v1::WORKER_STATE_LOST) continue;
    const auto lease = leases_.find(row.worker.worker_id());
    if (lease != leases_.end()) row.worker.set_last_heartbeat_unix_ms(lease->second.last_heartbeat_unix_ms);
    workers.push_back(std::move(row.worker));
  }
  std::sort(workers.begin(), workers.end(),
            [](const v1::Worker& a, const v1::Worker& b) { return a.worker_id() < b.worker_id(); });
  v1::ListWorkersResponse response;
  for (auto& w : workers) *response.add_workers() = std::move(w);
  return response;
}

int Coordinator::expire_leases() {
  std::unique_lock<std::mutex> lock(mu_);
  const auto now = Clock::now();
  int lost = 0;
  for (auto it = leases_.begin(); it != leases_.end();) {
    if (it->second.deadline > now) {
      ++it;
      continue;
    }
    const std::string worker_id = it->first;
    const auto silent_ms = now_ms() - it->second.last_heartbeat_unix_ms;
    it = leases_.erase(it);
    auto row = store_.worker(worker_id);
    if (!row || row->worker.state() == v1::WORKER_STATE_LOST) continue;
    SqliteTransaction tx(store_.db());
    fail_assignment_of_lost_worker_locked(worker_id, "lost: no heartbeat for " + std::to_string(silent_ms) + " ms");
    row = store_.worker(worker_id);
    row->worker.set_state(v1::WORKER_STATE_LOST);
    row->worker.set_last_heartbeat_unix_ms(now_ms() - silent_ms);
    row->worker.clear_assignment_id();
    row->worker.clear_experiment_id();
    store_.put_worker(*row);
    tx.commit();
    spdlog::warn("coordinator: worker {} lost (no heartbeat for {} ms)", worker_id, silent_ms);
    ++lost;
  }
  if (lost > 0) {
    schedule_locked();
    publish_gauges_locked();
    lock.unlock();
    changed_.notify_all();
  }
  return lost;
}

}  // namespace toda::server
