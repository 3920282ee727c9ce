#include "server/coordinator_store.h"

#include <stdexcept>

namespace toda::server {

namespace {

// Version 1: the first schema.
constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE experiments (
  id TEXT PRIMARY KEY,
  seq INTEGER NOT NULL UNIQUE,
  state INTEGER NOT NULL,
  idempotency_key TEXT UNIQUE,
  submitted_yaml TEXT NOT NULL,
  max_attempts INTEGER NOT NULL,
  record BLOB NOT NULL
);
CREATE INDEX experiments_state ON experiments(state, seq);
CREATE TABLE stage_attempts (
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  stage INTEGER NOT NULL,
  generation INTEGER NOT NULL,
  status INTEGER NOT NULL,
  start_step INTEGER NOT NULL,
  counts_toward_limit INTEGER NOT NULL,
  rendezvous BLOB NOT NULL,
  error TEXT NOT NULL,
  created_ms INTEGER NOT NULL,
  started_ms INTEGER NOT NULL,
  ended_ms INTEGER NOT NULL,
  PRIMARY KEY (experiment_id, stage, generation)
);
CREATE TABLE assignments (
  id TEXT PRIMARY KEY,
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  stage INTEGER NOT NULL,
  generation INTEGER NOT NULL,
  worker_id TEXT NOT NULL,
  status INTEGER NOT NULL,
  released INTEGER NOT NULL,
  spec BLOB NOT NULL
);
CREATE INDEX assignments_attempt ON assignments(experiment_id, stage, generation);
CREATE INDEX assignments_worker ON assignments(worker_id, released);
CREATE TABLE events (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  time_ms INTEGER NOT NULL,
  record BLOB NOT NULL
);
CREATE INDEX events_experiment ON events(experiment_id, seq);
CREATE TABLE results (
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  idx INTEGER NOT NULL,
  record BLOB NOT NULL,
  PRIMARY KEY (experiment_id, idx)
);
CREATE TABLE workers (
  id TEXT PRIMARY KEY,
  seq INTEGER NOT NULL UNIQUE,
  store_port INTEGER NOT NULL,
  record BLOB NOT NULL
);
CREATE TABLE artifacts (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  stage INTEGER NOT NULL,
  generation INTEGER NOT NULL,
  kind INTEGER NOT NULL,
  uri TEXT NOT NULL,
  step INTEGER NOT NULL,
  final INTEGER NOT NULL,
  created_ms INTEGER NOT NULL
);
CREATE INDEX artifacts_experiment ON artifacts(experiment_id, id);
)sql";

// Version 2: every experiment records its owner; experiments stored before
// have none ('').
constexpr const char* kSchemaV2 = R"sql(
ALTER TABLE experiments ADD COLUMN owner TEXT NOT NULL DEFAULT '';
)sql";

constexpr const char* kSchemaV3 = R"sql(
CREATE TABLE stage_profiles (
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  idx INTEGER NOT NULL,
  record BLOB NOT NULL,
  PRIMARY KEY (experiment_id, idx)
);
)sql";

// Version 4: worker log lines (Workers.SendLogs), capped per experiment,
// with the count of those dropped; named counters (the highest submission
// number, which a deleted experiment must not give back).
constexpr const char* kSchemaV4 = R"sql(
CREATE TABLE logs (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  experiment_id TEXT NOT NULL REFERENCES experiments(id),
  stage INTEGER NOT NULL,
  rank INTEGER NOT NULL,
  record BLOB NOT NULL
);
CREATE INDEX logs_experiment ON logs(experiment_id, seq);
CREATE TABLE log_drops (
  experiment_id TEXT PRIMARY KEY REFERENCES experiments(id),
  dropped INTEGER NOT NULL
);
CREATE TABLE counters (
  name TEXT PRIMARY KEY,
  value INTEGER NOT NULL
);
)sql";

template <typename Message>
Message parse_record(const std::string& bytes, const char* what, const std::string& path) {
  Message m;
  if (!m.ParseFromString(bytes)) {
    throw std::runtime_error("database '" + path + "': a stored " + std::string(what) +
                             " record does not parse");
  }
  return m;
}

ExperimentRow read_experiment(const SqliteStatement& st, const std::string& path) {
  // Columns: seq, submitted_yaml, max_attempts, record, owner.
  ExperimentRow row;
  row.seq = st.int64(0);
  row.submitted_yaml = st.text(1);
  row.max_attempts = static_cast<int>(st.int64(2));
  row.experiment = parse_record<v1::Experiment>(st.blob(3), "experiment", path);
  row.experiment.set_owner(st.text(4));
  return row;
}

constexpr const char* kExperimentColumns =
    "SELECT seq, submitted_yaml, max_attempts, record, owner FROM experiments ";

AttemptRow read_attempt(const SqliteStatement& st, const std::string& path) {
  AttemptRow a;
  a.experiment_id = st.text(0);
  a.stage = static_cast<v1::Stage>(st.int64(1));
  a.generation = static_cast<int>(st.int64(2));
  a.status = static_cast<v1::AttemptStatus>(st.int64(3));
  a.start_step = st.int64(4);
  a.counts_toward_limit = st.int64(5) != 0;
  a.rendezvous = parse_record<v1::Rendezvous>(st.blob(6), "rendezvous", path);
  a.error = st.text(7);
  a.created_unix_ms = st.int64(8);
  a.started_unix_ms = st.int64(9);
  a.ended_unix_ms = st.int64(10);
  return a;
}

constexpr const char* kAttemptColumns =
    "SELECT experiment_id, stage, generation, status, start_step, counts_toward_limit, rendezvous, "
    "error, created_ms, started_ms, ended_ms FROM stage_attempts ";

AssignmentRow read_assignment(const SqliteStatement& st, const std::string& path) {
  AssignmentRow a;
  a.worker_id = st.text(0);
  a.status = static_cast<AssignmentStatus>(st.int64(1));
  a.released = st.int64(2) != 0;
  a.spec = parse_record<v1::Assignment>(st.blob(3), "assignment", path);
  return a;
}

constexpr const char* kAssignmentColumns = "SELECT worker_id, status, released, spec FROM assignments ";

}  // namespace

CoordinatorStore::CoordinatorStore(const std::string& path) : db_(path) { migrate(); }

int CoordinatorStore::schema_version() {
  auto st = db_.prepare("PRAGMA user_version");
  return st.step() ? static_cast<int>(st.int64(0)) : 0;
}

void CoordinatorStore::migrate() {
  const int version = schema_version();
  if (version > kSchemaVersion) {
    throw std::runtime_error("database '" + db_.path() + "' has schema version " + std::to_string(version) +
                             ", newer than this toda's " + std::to_string(kSchemaVersion) +
                             "; use a newer toda or another database");
  }
  if (version == kSchemaVersion) return;
  SqliteTransaction tx(db_);
  // Each step takes the file from version v to v + 1.
  if (version == 0) {
    auto st = db_.prepare("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table'");
    if (st.step() && st.int64(0) != 0) {
      throw std::runtime_error("database '" + db_.path() +
                               "' has tables but no toda schema version; it is not a coordinator database");
    }
    db_.exec(kSchemaV1);
  }
  if (version <= 1) db_.exec(kSchemaV2);
  if (version <= 2) db_.exec(kSchemaV3);
  if (version <= 3) db_.exec(kSchemaV4);
  db_.exec("PRAGMA user_version = " + std::to_string(kSchemaVersion));
  tx.commit();
}

void CoordinatorStore::put_experiment(const ExperimentRow& row) {
  const auto& e = row.experiment;
  db_.prepare(
         "INSERT INTO experiments (id, seq, state, idempotency_key, submitted_yaml, max_attempts, record, owner) "
         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8) ON CONFLICT(id) DO UPDATE SET state = excluded.state, "
         "record = excluded.record")
      .bind(1, e.id())
      .bind(2, row.seq)
      .bind(3, static_cast<int>(e.state()))
      .bind_optional(4, e.idempotency_key())
      .bind(5, row.submitted_yaml)
      .bind(6, row.max_attempts)
      .bind_blob(7, e.SerializeAsString())
      .bind(8, e.owner())
      .run();
}

std::optional<ExperimentRow> CoordinatorStore::experiment(const std::string& id) {
  auto st = db_.prepare(std::string(kExperimentColumns) + "WHERE id = ?1");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  return read_experiment(st, db_.path());
}

std::optional<ExperimentRow> CoordinatorStore::experiment_by_key(const std::string& key) {
  if (key.empty()) return std::nullopt;
  auto st = db_.prepare(std::string(kExperimentColumns) + "WHERE idempotency_key = ?1");
  st.bind(1, key);
  if (!st.step()) return std::nullopt;
  return read_experiment(st, db_.path());
}

std::vector<ExperimentRow> CoordinatorStore::list_experiments(const std::vector<v1::ExperimentState>& states,
                                                              std::int64_t before_seq, int limit) {
  std::string sql = std::string(kExperimentColumns) + "WHERE (?1 = 0 OR seq < ?1)";
  if (!states.empty()) {
    sql += " AND state IN (";
    for (std::size_t i = 0; i < states.size(); ++i) sql += (i ? ", " : "") + std::to_string(static_cast<int>(states[i]));
    sql += ")";
  }
  sql += " ORDER BY seq DESC LIMIT ?2";
  auto st = db_.prepare(sql);
  st.bind(1, before_seq).bind(2, limit);
  std::vector<ExperimentRow> rows;
  while (st.step()) rows.push_back(read_experiment(st, db_.path()));
  return rows;
}

std::vector<ExperimentRow> CoordinatorStore::active_experiments() {
  auto st = db_.prepare(std::string(kExperimentColumns) + "WHERE state NOT IN (?1, ?2, ?3) ORDER BY seq");
  st.bind(1, static_cast<int>(v1::EXPERIMENT_STATE_SUCCEEDED))
      .bind(2, static_cast<int>(v1::EXPERIMENT_STATE_FAILED))
      .bind(3, static_cast<int>(v1::EXPERIMENT_STATE_CANCELLED));
  std::vector<ExperimentRow> rows;
  while (st.step()) rows.push_back(read_experiment(st, db_.path()));
  return rows;
}

std::vector<ExperimentRow> CoordinatorStore::pending_experiments() {
  // Only an experiment's current attempt can be PENDING: every earlier one
  // has ended.
  auto st = db_.prepare(std::string(kExperimentColumns) +
                        "WHERE state NOT IN (?1, ?2, ?3) AND EXISTS (SELECT 1 FROM stage_attempts a "
                        "WHERE a.experiment_id = experiments.id AND a.status = ?4) ORDER BY seq");
  st.bind(1, static_cast<int>(v1::EXPERIMENT_STATE_SUCCEEDED))
      .bind(2, static_cast<int>(v1::EXPERIMENT_STATE_FAILED))
      .bind(3, static_cast<int>(v1::EXPERIMENT_STATE_CANCELLED))
      .bind(4, static_cast<int>(v1::ATTEMPT_STATUS_PENDING));
  std::vector<ExperimentRow> rows;
  while (st.step()) rows.push_back(read_experiment(st, db_.path()));
  return rows;
}

std::int64_t CoordinatorStore::max_experiment_seq() {
  auto st = db_.prepare(
      "SELECT MAX((SELECT COALESCE(MAX(seq), 0) FROM experiments), "
      "(SELECT COALESCE(MAX(value), 0) FROM counters WHERE name = 'experiment_seq'))");
  return st.step() ? st.int64(0) : 0;
}

std::map<v1::ExperimentState, int> CoordinatorStore::experiment_counts() {
  auto st = db_.prepare("SELECT state, COUNT(*) FROM experiments GROUP BY state");
  std::map<v1::ExperimentState, int> counts;
  while (st.step()) counts[static_cast<v1::ExperimentState>(st.int64(0))] = static_cast<int>(st.int64(1));
  return counts;
}

void CoordinatorStore::put_attempt(const AttemptRow& a) {
  db_.prepare(
         "INSERT OR REPLACE INTO stage_attempts (experiment_id, stage, generation, status, start_step, "
         "counts_toward_limit, rendezvous, error, created_ms, started_ms, ended_ms) "
         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)")
      .bind(1, a.experiment_id)
      .bind(2, static_cast<int>(a.stage))
      .bind(3, a.generation)
      .bind(4, static_cast<int>(a.status))
      .bind(5, a.start_step)
      .bind(6, a.counts_toward_limit ? 1 : 0)
      .bind_blob(7, a.rendezvous.SerializeAsString())
      .bind(8, a.error)
      .bind(9, a.created_unix_ms)
      .bind(10, a.started_unix_ms)
      .bind(11, a.ended_unix_ms)
      .run();
}

std::optional<AttemptRow> CoordinatorStore::attempt(const std::string& experiment_id, v1::Stage stage,
                                                    int generation) {
  auto st = db_.prepare(std::string(kAttemptColumns) +
                        "WHERE experiment_id = ?1 AND stage = ?2 AND generation = ?3");
  st.bind(1, experiment_id).bind(2, static_cast<int>(stage)).bind(3, generation);
  if (!st.step()) return std::nullopt;
  return read_attempt(st, db_.path());
}

std::vector<AttemptRow> CoordinatorStore::attempts(const std::string& experiment_id) {
  auto st = db_.prepare(std::string(kAttemptColumns) + "WHERE experiment_id = ?1 ORDER BY stage, generation");
  st.bind(1, experiment_id);
  std::vector<AttemptRow> rows;
  while (st.step()) rows.push_back(read_attempt(st, db_.path()));
  return rows;
}

void CoordinatorStore::put_assignment(const AssignmentRow& a) {
  db_.prepare(
         "INSERT OR REPLACE INTO assignments (id, experiment_id, stage, generation, worker_id, status, "
         "released, spec) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)")
      .bind(1, a.spec.assignment_id())
      .bind(2, a.spec.experiment_id())
      .bind(3, static_cast<int>(a.spec.stage()))
      .bind(4, a.spec.generation())
      .bind(5, a.worker_id)
      .bind(6, static_cast<int>(a.status))
      .bind(7, a.released ? 1 : 0)
      .bind_blob(8, a.spec.SerializeAsString())
      .run();
}

std::optional<AssignmentRow> CoordinatorStore::assignment(const std::string& assignment_id) {
  auto st = db_.prepare(std::string(kAssignmentColumns) + "WHERE id = ?1");
  st.bind(1, assignment_id);
  if (!st.step()) return std::nullopt;
  return read_assignment(st, db_.path());
}

std::vector<AssignmentRow> CoordinatorStore::assignments_of_attempt(const std::string& experiment_id,
                                                                    v1::Stage stage, int generation) {
  auto st = db_.prepare(std::string(kAssignmentColumns) +
                        "WHERE experiment_id = ?1 AND stage = ?2 AND generation = ?3 ORDER BY rowid");
  st.bind(1, experiment_id).bind(2, static_cast<int>(stage)).bind(3, generation);
  std::vector<AssignmentRow> rows;
  while (st.step()) rows.push_back(read_assignment(st, db_.path()));
  return rows;
}

std::vector<AssignmentRow> CoordinatorStore::unreleased_assignments(const std::string& worker_id) {
  auto st = db_.prepare(std::string(kAssignmentColumns) + "WHERE worker_id = ?1 AND released = 0 ORDER BY rowid");
  st.bind(1, worker_id);
  std::vector<AssignmentRow> rows;
  while (st.step()) rows.push_back(read_assignment(st, db_.path()));
  return rows;
}

std::vector<AssignmentRow> CoordinatorStore::live_assignments() {
  auto st = db_.prepare(std::string(kAssignmentColumns) + "WHERE status = 0 ORDER BY rowid");
  std::vector<AssignmentRow> rows;
  while (st.step()) rows.push_back(read_assignment(st, db_.path()));
  return rows;
}

std::int64_t CoordinatorStore::append_event(v1::ExperimentEvent event) {
  event.clear_sequence();
  db_.prepare("INSERT INTO events (experiment_id, time_ms, record) VALUES (?1, ?2, ?3)")
      .bind(1, event.experiment_id())
      .bind(2, event.time_unix_ms())
      .bind_blob(3, event.SerializeAsString())
      .run();
  return db_.last_insert_rowid();
}

std::vector<v1::ExperimentEvent> CoordinatorStore::events_after(const std::string& experiment_id,
                                                                std::int64_t after_seq, int limit) {
  auto st = db_.prepare(
      "SELECT seq, record FROM events WHERE experiment_id = ?1 AND seq > ?2 ORDER BY seq LIMIT ?3");
  st.bind(1, experiment_id).bind(2, after_seq).bind(3, limit);
  std::vector<v1::ExperimentEvent> events;
  while (st.step()) {
    auto e = parse_record<v1::ExperimentEvent>(st.blob(1), "event", db_.path());
    e.set_sequence(st.int64(0));
    events.push_back(std::move(e));
  }
  return events;
}

std::int64_t CoordinatorStore::last_event_seq(const std::string& experiment_id) {
  auto st = db_.prepare("SELECT COALESCE(MAX(seq), 0) FROM events WHERE experiment_id = ?1");
  st.bind(1, experiment_id);
  return st.step() ? st.int64(0) : 0;
}

void CoordinatorStore::append_result(const std::string& experiment_id, const v1::ResultRow& row) {
  db_.prepare(
         "INSERT INTO results (experiment_id, idx, record) VALUES (?1, "
         "(SELECT COALESCE(MAX(idx), -1) + 1 FROM results WHERE experiment_id = ?1), ?2)")
      .bind(1, experiment_id)
      .bind_blob(2, row.SerializeAsString())
      .run();
}

std::vector<v1::ResultRow> CoordinatorStore::results(const std::string& experiment_id) {
  auto st = db_.prepare("SELECT record FROM results WHERE experiment_id = ?1 ORDER BY idx");
  st.bind(1, experiment_id);
  std::vector<v1::ResultRow> rows;
  while (st.step()) rows.push_back(parse_record<v1::ResultRow>(st.blob(0), "result", db_.path()));
  return rows;
}

void CoordinatorStore::append_profile(const std::string& experiment_id, const v1::StageProfile& profile) {
  db_.prepare(
         "INSERT INTO stage_profiles (experiment_id, idx, record) VALUES (?1, "
         "(SELECT COALESCE(MAX(idx), -1) + 1 FROM stage_profiles WHERE experiment_id = ?1), ?2)")
      .bind(1, experiment_id)
      .bind_blob(2, profile.SerializeAsString())
      .run();
}

std::vector<v1::StageProfile> CoordinatorStore::profiles(const std::string& experiment_id) {
  auto st = db_.prepare("SELECT record FROM stage_profiles WHERE experiment_id = ?1 ORDER BY idx");
  st.bind(1, experiment_id);
  std::vector<v1::StageProfile> out;
  while (st.step()) out.push_back(parse_record<v1::StageProfile>(st.blob(0), "stage profile", db_.path()));
  return out;
}

void CoordinatorStore::put_worker(const WorkerRow& w) {
  db_.prepare("INSERT OR REPLACE INTO workers (id, seq, store_port, record) VALUES (?1, ?2, ?3, ?4)")
      .bind(1, w.worker.worker_id())
      .bind(2, w.seq)
      .bind(3, w.store_port)
      .bind_blob(4, w.worker.SerializeAsString())
      .run();
}

std::optional<WorkerRow> CoordinatorStore::worker(const std::string& worker_id) {
  auto st = db_.prepare("SELECT seq, store_port, record FROM workers WHERE id = ?1");
  st.bind(1, worker_id);
  if (!st.step()) return std::nullopt;
  WorkerRow w;
  w.seq = st.int64(0);
  w.store_port = static_cast<int>(st.int64(1));
  w.worker = parse_record<v1::Worker>(st.blob(2), "worker", db_.path());
  return w;
}

std::vector<WorkerRow> CoordinatorStore::workers() {
  auto st = db_.prepare("SELECT seq, store_port, record FROM workers ORDER BY seq");
  std::vector<WorkerRow> rows;
  while (st.step()) {
    WorkerRow w;
    w.seq = st.int64(0);
    w.store_port = static_cast<int>(st.int64(1));
    w.worker = parse_record<v1::Worker>(st.blob(2), "worker", db_.path());
    rows.push_back(std::move(w));
  }
  return rows;
}

std::int64_t CoordinatorStore::max_worker_seq() {
  auto st = db_.prepare("SELECT COALESCE(MAX(seq), 0) FROM workers");
  return st.step() ? st.int64(0) : 0;
}

void CoordinatorStore::add_artifact(const std::string& experiment_id, const v1::Artifact& a,
                                    std::int64_t created_unix_ms) {
  db_.prepare(
         "INSERT INTO artifacts (experiment_id, stage, generation, kind, uri, step, final, created_ms) "
         "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)")
      .bind(1, experiment_id)
      .bind(2, static_cast<int>(a.stage()))
      .bind(3, a.generation())
      .bind(4, static_cast<int>(a.kind()))
      .bind(5, a.uri())
      .bind(6, a.step())
      .bind(7, a.final() ? 1 : 0)
      .bind(8, created_unix_ms)
      .run();
}

std::vector<v1::Artifact> CoordinatorStore::artifacts(const std::string& experiment_id) {
  auto st = db_.prepare(
      "SELECT stage, generation, kind, uri, step, final FROM artifacts WHERE experiment_id = ?1 ORDER BY id");
  st.bind(1, experiment_id);
  std::vector<v1::Artifact> rows;
  while (st.step()) {
    v1::Artifact a;
    a.set_stage(static_cast<v1::Stage>(st.int64(0)));
    a.set_generation(static_cast<int>(st.int64(1)));
    a.set_kind(static_cast<v1::ArtifactKind>(st.int64(2)));
    a.set_uri(st.text(3));
    a.set_step(st.int64(4));
    a.set_final(st.int64(5) != 0);
    rows.push_back(std::move(a));
  }
  return rows;
}

std::int64_t CoordinatorStore::append_logs(const std::string& experiment_id, const std::vector<v1::LogLine>& lines,
                                           int keep) {
  for (const auto& line : lines) {
    db_.prepare("INSERT INTO logs (experiment_id, stage, rank, record) VALUES (?1, ?2, ?3, ?4)")
        .bind(1, experiment_id)
        .bind(2, static_cast<int>(line.stage()))
        .bind(3, line.rank())
        .bind_blob(4, line.SerializeAsString())
        .run();
  }
  // The newest `keep` stay; the index on (experiment_id, seq) finds the
  // cut without reading the others.
  db_.prepare(
         "DELETE FROM logs WHERE experiment_id = ?1 AND seq <= (SELECT seq FROM logs WHERE experiment_id = ?1 "
         "ORDER BY seq DESC LIMIT 1 OFFSET ?2)")
      .bind(1, experiment_id)
      .bind(2, keep)
      .run();
  const std::int64_t dropped = sqlite3_changes(db_.handle());
  if (dropped > 0) add_dropped_logs(experiment_id, dropped);
  return dropped;
}

namespace {

// The WHERE clause of a log query: experiment ?1, stage ?2 (0: all), rank ?3 (< 0: all).
constexpr const char* kLogFilter = "WHERE experiment_id = ?1 AND (?2 = 0 OR stage = ?2) AND (?3 < 0 OR rank = ?3) ";

}  // namespace

std::vector<v1::LogLine> CoordinatorStore::logs_after(const std::string& experiment_id, std::int64_t after_seq,
                                                      v1::Stage stage, int rank, int limit) {
  auto st = db_.prepare(std::string("SELECT seq, record FROM logs ") + kLogFilter +
                        "AND seq > ?4 ORDER BY seq LIMIT ?5");
  st.bind(1, experiment_id).bind(2, static_cast<int>(stage)).bind(3, rank).bind(4, after_seq).bind(5, limit);
  std::vector<v1::LogLine> lines;
  while (st.step()) {
    auto line = parse_record<v1::LogLine>(st.blob(1), "log line", db_.path());
    line.set_sequence(st.int64(0));
    lines.push_back(std::move(line));
  }
  return lines;
}

std::int64_t CoordinatorStore::log_tail_start(const std::string& experiment_id, v1::Stage stage, int rank,
                                              int tail) {
  auto st = db_.prepare(std::string("SELECT seq FROM logs ") + kLogFilter + "ORDER BY seq DESC LIMIT 1 OFFSET ?4");
  st.bind(1, experiment_id).bind(2, static_cast<int>(stage)).bind(3, rank).bind(4, tail);
  return st.step() ? st.int64(0) : 0;
}

void CoordinatorStore::add_dropped_logs(const std::string& experiment_id, std::int64_t count) {
  db_.prepare(
         "INSERT INTO log_drops (experiment_id, dropped) VALUES (?1, ?2) "
         "ON CONFLICT(experiment_id) DO UPDATE SET dropped = dropped + excluded.dropped")
      .bind(1, experiment_id)
      .bind(2, count)
      .run();
}

std::int64_t CoordinatorStore::dropped_logs(const std::string& experiment_id) {
  auto st = db_.prepare("SELECT dropped FROM log_drops WHERE experiment_id = ?1");
  st.bind(1, experiment_id);
  return st.step() ? st.int64(0) : 0;
}

bool CoordinatorStore::has_unreleased_assignments(const std::string& experiment_id) {
  auto st = db_.prepare("SELECT 1 FROM assignments WHERE experiment_id = ?1 AND released = 0 LIMIT 1");
  st.bind(1, experiment_id);
  return st.step();
}

void CoordinatorStore::delete_experiment(const std::string& experiment_id) {
  const auto row = experiment(experiment_id);
  if (!row) return;
  db_.prepare(
         "INSERT INTO counters (name, value) VALUES ('experiment_seq', ?1) "
         "ON CONFLICT(name) DO UPDATE SET value = MAX(value, excluded.value)")
      .bind(1, row->seq)
      .run();
  // Children first: they reference the experiment.
  for (const char* table : {"logs", "log_drops", "stage_profiles", "results", "artifacts", "events", "assignments",
                            "stage_attempts", "experiments"}) {
    const std::string column = std::string(table) == "experiments" ? "id" : "experiment_id";
    db_.prepare(std::string("DELETE FROM ") + table + " WHERE " + column + " = ?1").bind(1, experiment_id).run();
  }
}

}  // namespace toda::server
