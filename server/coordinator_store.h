// The coordinator's durable state in one SQLite file (WAL): experiments,
// stage attempts, assignments, the event log, results, workers and artifacts.
//
// The schema is versioned with PRAGMA user_version: a fresh file gets the
// current schema, an older one is migrated in place, and a file written by a
// newer toda is refused rather than misread. Records are stored as their
// toda.v1 messages next to the columns that queries filter and sort on, so a
// restarted coordinator sees exactly what the previous one stored.
//
// Not thread-safe; the coordinator serialises every call under its lock and
// groups related writes in one SqliteTransaction.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "server/sqlite_db.h"
#include "toda/v1/experiments.pb.h"
#include "toda/v1/workers.pb.h"

namespace toda::server {

struct ExperimentRow {
  v1::Experiment experiment;
  std::int64_t seq = 0;         // submission order, from 1
  std::string submitted_yaml;   // the config as submitted (idempotency checks)
  int max_attempts = 3;
};

struct AttemptRow {
  std::string experiment_id;
  v1::Stage stage = v1::STAGE_UNSPECIFIED;
  int generation = 0;
  v1::AttemptStatus status = v1::ATTEMPT_STATUS_PENDING;
  std::int64_t start_step = 0;      // resume point handed to the group
  bool counts_toward_limit = true;  // false for attempts ended by a coordinator restart
  v1::Rendezvous rendezvous;        // set when scheduled
  std::string error;
  std::int64_t created_unix_ms = 0;
  std::int64_t started_unix_ms = 0;
  std::int64_t ended_unix_ms = 0;
};

enum class AssignmentStatus { kLive = 0, kSucceeded = 1, kFailed = 2, kAborted = 3 };

struct AssignmentRow {
  v1::Assignment spec;
  std::string worker_id;
  AssignmentStatus status = AssignmentStatus::kLive;
  // True once the worker is free of it: it completed it, or acknowledged the
  // abort, or was lost. An aborted, unreleased assignment keeps its worker BUSY.
  bool released = false;
};

struct WorkerRow {
  v1::Worker worker;
  std::int64_t seq = 0;  // registration order, from 1
  int store_port = 0;    // trainers: the TCPStore port it offered (0: none)
};

class CoordinatorStore {
 public:
  // 1: the first schema; 2: experiments.owner (the submitting principal);
  // 3: stage profiles; 4: worker log lines, their drop counts, and counters
  // that outlive a deleted experiment (the id sequence).
  static constexpr int kSchemaVersion = 4;

  // Opens or creates the database at `path`. Throws std::runtime_error when
  // the file cannot be opened or has a schema newer than kSchemaVersion.
  explicit CoordinatorStore(const std::string& path);

  SqliteDb& db() { return db_; }
  int schema_version();

  void put_experiment(const ExperimentRow& row);
  std::optional<ExperimentRow> experiment(const std::string& id);
  std::optional<ExperimentRow> experiment_by_key(const std::string& idempotency_key);
  // Newest first; `before_seq` 0 means from the newest; states empty = all.
  std::vector<ExperimentRow> list_experiments(const std::vector<v1::ExperimentState>& states,
                                              std::int64_t before_seq, int limit);
  // Experiments not in a final state, oldest first (scheduling order).
  std::vector<ExperimentRow> active_experiments();
  // Active experiments whose current attempt waits for workers, oldest first.
  std::vector<ExperimentRow> pending_experiments();
  // The highest submission number ever given, deleted experiments included
  // (so that an id is never handed out twice).
  std::int64_t max_experiment_seq();
  std::map<v1::ExperimentState, int> experiment_counts();

  void put_attempt(const AttemptRow& row);
  std::optional<AttemptRow> attempt(const std::string& experiment_id, v1::Stage stage, int generation);
  // Ordered by stage, then generation.
  std::vector<AttemptRow> attempts(const std::string& experiment_id);

  void put_assignment(const AssignmentRow& row);
  std::optional<AssignmentRow> assignment(const std::string& assignment_id);
  std::vector<AssignmentRow> assignments_of_attempt(const std::string& experiment_id, v1::Stage stage,
                                                    int generation);
  // The worker's assignments it is not yet released from.
  std::vector<AssignmentRow> unreleased_assignments(const std::string& worker_id);
  std::vector<AssignmentRow> live_assignments();

  // Stores the event and returns its sequence number (also written into the
  // stored message).
  std::int64_t append_event(v1::ExperimentEvent event);
  std::vector<v1::ExperimentEvent> events_after(const std::string& experiment_id, std::int64_t after_seq,
                                                int limit);
  // 0 when the experiment has no events.
  std::int64_t last_event_seq(const std::string& experiment_id);

  void append_result(const std::string& experiment_id, const v1::ResultRow& row);
  std::vector<v1::ResultRow> results(const std::string& experiment_id);
  void append_profile(const std::string& experiment_id, const v1::StageProfile& profile);
  std::vector<v1::StageProfile> profiles(const std::string& experiment_id);

  void put_worker(const WorkerRow& row);
  std::optional<WorkerRow> worker(const std::string& worker_id);
  // Ordered by registration.
  std::vector<WorkerRow> workers();
  std::int64_t max_worker_seq();

  void add_artifact(const std::string& experiment_id, const v1::Artifact& artifact,
                    std::int64_t created_unix_ms);
  // In registration order.
  std::vector<v1::Artifact> artifacts(const std::string& experiment_id);

  // Worker log lines. append_logs stores `lines` (their sequence numbers
  // are assigned here) and then drops the experiment's oldest lines beyond
  // `keep`; returns how many it dropped (also added to dropped_logs).
  std::int64_t append_logs(const std::string& experiment_id, const std::vector<v1::LogLine>& lines, int keep);
  // Lines after `after_seq`, oldest first, of one stage (UNSPECIFIED: all)
  // and one rank (< 0: all), at most `limit`.
  std::vector<v1::LogLine> logs_after(const std::string& experiment_id, std::int64_t after_seq, v1::Stage stage,
                                      int rank, int limit);
  // The sequence number after which the newest `tail` matching lines begin
  // (0 when there are no more than `tail`).
  std::int64_t log_tail_start(const std::string& experiment_id, v1::Stage stage, int rank, int tail);
  void add_dropped_logs(const std::string& experiment_id, std::int64_t count);
  std::int64_t dropped_logs(const std::string& experiment_id);

  // Whether a worker still holds one of the experiment's assignments.
  bool has_unreleased_assignments(const std::string& experiment_id);
  // Removes every row of the experiment (its record, attempts, assignments,
  // events, results, profiles, artifacts, logs); its submission number stays
  // taken.
  void delete_experiment(const std::string& experiment_id);

 private:
  void migrate();
  SqliteDb db_;
};

}  // namespace toda::server
