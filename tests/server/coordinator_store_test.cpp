#include "server/coordinator_store.h"

#include <gtest/gtest.h>

#include <fstream>

#include "server/sqlite_db.h"
#include "server_test_support.h"

namespace toda::server {
namespace {

using testing_support::ScratchDir;

ExperimentRow make_experiment(const std::string& id, std::int64_t seq, v1::ExperimentState state,
                              const std::string& key = "") {
  ExperimentRow row;
  row.seq = seq;
  row.submitted_yaml = "seed: " + std::to_string(seq) + "\n";
  row.max_attempts = 4;
  row.experiment.set_id(id);
  row.experiment.set_state(state);
  row.experiment.set_idempotency_key(key);
  row.experiment.add_plan()->set_stage(v1::STAGE_TARGETMIX);
  return row;
}

TEST(CoordinatorStore, FreshFileGetsTheSchemaInWalMode) {
  ScratchDir dir("store_fresh");
  CoordinatorStore store(dir.path + "/c.db");
  EXPECT_EQ(store.schema_version(), CoordinatorStore::kSchemaVersion);
  EXPECT_EQ(store.db().journal_mode(), "wal");
  EXPECT_EQ(store.max_experiment_seq(), 0);
  EXPECT_FALSE(store.experiment("exp-1").has_value());
}

TEST(CoordinatorStore, EverythingSurvivesReopening) {
  ScratchDir dir("store_reopen");
  const std::string path = dir.path + "/c.db";
  {
    CoordinatorStore store(path);
    store.put_experiment(make_experiment("exp-000001", 1, v1::EXPERIMENT_STATE_QUEUED, "key-1"));
    store.put_experiment(make_experiment("exp-000002", 2, v1::EXPERIMENT_STATE_SUCCEEDED));
    store.put_experiment(make_experiment("exp-000003", 3, v1::EXPERIMENT_STATE_ADVMIX));
    AttemptRow a;
    a.experiment_id = "exp-000003";
    a.stage = v1::STAGE_ADVMIX;
    a.generation = 2;
    a.status = v1::ATTEMPT_STATUS_RUNNING;
    a.start_step = 40;
    a.counts_toward_limit = false;
    a.rendezvous.set_host("10.0.0.5");
    a.rendezvous.set_port(29501);
    store.put_attempt(a);
    AssignmentRow as;
    as.spec.set_assignment_id("exp-000003/advmix/g2/trainer0");
    as.spec.set_experiment_id("exp-000003");
    as.spec.set_stage(v1::STAGE_ADVMIX);
    as.spec.set_generation(2);
    as.worker_id = "trainer-0001";
    store.put_assignment(as);
    v1::ExperimentEvent ev;
    ev.set_experiment_id("exp-000003");
    ev.set_time_unix_ms(5);
    ev.mutable_state_change()->set_to_state(v1::EXPERIMENT_STATE_ADVMIX);
    EXPECT_EQ(store.append_event(ev), 1);
    EXPECT_EQ(store.append_event(ev), 2);
    v1::ResultRow r;
    r.set_run("toda");
    r.set_ap(0.75);
    r.set_nds(0.68);
    store.append_result("exp-000002", r);
    r.set_run("teacher");
    store.append_result("exp-000002", r);
    WorkerRow w;
    w.seq = 1;
    w.store_port = 29400;
    w.worker.set_worker_id("trainer-0001");
    w.worker.set_state(v1::WORKER_STATE_BUSY);
    store.put_worker(w);
    v1::Artifact art;
    art.set_kind(v1::ARTIFACT_KIND_CHECKPOINT);
    art.set_uri("/shared/ckpt-40.pt");
    art.set_stage(v1::STAGE_ADVMIX);
    art.set_generation(1);
    art.set_step(40);
    store.add_artifact("exp-000003", art, 9);
  }
  CoordinatorStore store(path);
  EXPECT_EQ(store.max_experiment_seq(), 3);
  ASSERT_TRUE(store.experiment_by_key("key-1").has_value());
  EXPECT_EQ(store.experiment_by_key("key-1")->experiment.id(), "exp-000001");
  EXPECT_FALSE(store.experiment_by_key("").has_value());
  EXPECT_EQ(store.experiment("exp-000002")->max_attempts, 4);
  EXPECT_EQ(store.experiment("exp-000002")->submitted_yaml, "seed: 2\n");

  const auto active = store.active_experiments();
  ASSERT_EQ(active.size(), 2u);
  EXPECT_EQ(active[0].experiment.id(), "exp-000001");  // oldest first
  EXPECT_EQ(active[1].experiment.id(), "exp-000003");

  EXPECT_TRUE(store.pending_experiments().empty());  // exp-000003's attempt runs
  AttemptRow pending;
  pending.experiment_id = "exp-000001";
  pending.stage = v1::STAGE_TARGETMIX;
  store.put_attempt(pending);
  ASSERT_EQ(store.pending_experiments().size(), 1u);
  EXPECT_EQ(store.pending_experiments()[0].experiment.id(), "exp-000001");

  const auto a = store.attempt("exp-000003", v1::STAGE_ADVMIX, 2);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->status, v1::ATTEMPT_STATUS_RUNNING);
  EXPECT_EQ(a->start_step, 40);
  EXPECT_FALSE(a->counts_toward_limit);
  EXPECT_EQ(a->rendezvous.port(), 29501);
  EXPECT_EQ(store.live_assignments().size(), 1u);
  EXPECT_EQ(store.unreleased_assignments("trainer-0001").size(), 1u);
  EXPECT_EQ(store.assignments_of_attempt("exp-000003", v1::STAGE_ADVMIX, 2).size(), 1u);
  EXPECT_EQ(store.last_event_seq("exp-000003"), 2);
  EXPECT_EQ(store.events_after("exp-000003", 1, 10).size(), 1u);
  EXPECT_EQ(store.events_after("exp-000003", 1, 10)[0].sequence(), 2);
  ASSERT_EQ(store.results("exp-000002").size(), 2u);
  EXPECT_EQ(store.results("exp-000002")[1].run(), "teacher");
  EXPECT_DOUBLE_EQ(store.results("exp-000002")[0].nds(), 0.68);
  EXPECT_EQ(store.worker("trainer-0001")->store_port, 29400);
  ASSERT_EQ(store.artifacts("exp-000003").size(), 1u);
  EXPECT_EQ(store.artifacts("exp-000003")[0].step(), 40);

  const auto counts = store.experiment_counts();
  EXPECT_EQ(counts.at(v1::EXPERIMENT_STATE_QUEUED), 1);
  EXPECT_EQ(counts.at(v1::EXPERIMENT_STATE_SUCCEEDED), 1);
}

TEST(CoordinatorStore, ListsNewestFirstWithStateFilterAndPaging) {
  ScratchDir dir("store_list");
  CoordinatorStore store(dir.path + "/c.db");
  for (int i = 1; i <= 5; ++i) {
    store.put_experiment(make_experiment("e" + std::to_string(i), i,
                                         i % 2 ? v1::EXPERIMENT_STATE_QUEUED : v1::EXPERIMENT_STATE_FAILED));
  }
  auto page = store.list_experiments({}, 0, 2);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].experiment.id(), "e5");
  EXPECT_EQ(page[1].experiment.id(), "e4");
  page = store.list_experiments({}, page[1].seq, 10);
  ASSERT_EQ(page.size(), 3u);
  EXPECT_EQ(page[0].experiment.id(), "e3");
  page = store.list_experiments({v1::EXPERIMENT_STATE_FAILED}, 0, 10);
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].experiment.id(), "e4");
  EXPECT_EQ(page[1].experiment.id(), "e2");
}

TEST(CoordinatorStore, UniqueIdempotencyKeyAndRollback) {
  ScratchDir dir("store_tx");
  CoordinatorStore store(dir.path + "/c.db");
  store.put_experiment(make_experiment("e1", 1, v1::EXPERIMENT_STATE_QUEUED, "k"));
  EXPECT_THROW(store.put_experiment(make_experiment("e2", 2, v1::EXPERIMENT_STATE_QUEUED, "k")), std::runtime_error);
  {
    SqliteTransaction tx(store.db());
    store.put_experiment(make_experiment("e3", 3, v1::EXPERIMENT_STATE_QUEUED));
    // no commit: rolled back
  }
  EXPECT_FALSE(store.experiment("e3").has_value());
  EXPECT_EQ(store.max_experiment_seq(), 1);
}

TEST(CoordinatorStore, RefusesNewerSchemasAndForeignDatabases) {
  ScratchDir dir("store_refuse");
  const std::string newer = dir.path + "/newer.db";
  {
    SqliteDb db(newer);
    db.exec("PRAGMA user_version = 99");
  }
  try {
    CoordinatorStore store(newer);
    FAIL() << "a newer schema was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 99"), std::string::npos) << e.what();
  }
  const std::string foreign = dir.path + "/foreign.db";
  {
    SqliteDb db(foreign);
    db.exec("CREATE TABLE t (x INTEGER)");
  }
  EXPECT_THROW(CoordinatorStore store(foreign), std::runtime_error);
  const std::string garbage = dir.path + "/garbage.db";
  std::ofstream(garbage) << "this is not an SQLite database, just text long enough to have a header........";
  EXPECT_THROW(CoordinatorStore store(garbage), std::runtime_error);
  EXPECT_THROW(CoordinatorStore store(dir.path + "/missing-dir/c.db"), std::runtime_error);
}

}  // namespace
}  // namespace toda::server
