// The Workers service over real gRPC on loopback: fake but real worker
// clients register, long-poll assignments, report and complete stages.
#include "server/workers_service.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <thread>
#include <tuple>

#include "augment/data/file_io.h"
#include "server/coordinator_store.h"
#include "server/experiment_state.h"
#include "server/rendezvous.h"
#include "server_test_support.h"
#include "tests/data/zip_fixture.h"

namespace toda::server {
namespace {

using namespace testing_support;

class WorkersServiceTest : public ::testing::Test {
 protected:
  void SetUp() override { start("127.0.0.1:0"); }
  void start(const std::string& listen) {
    auto options = loopback_options(dir_, 150);
    options.listen = listen;
    server_ = std::make_unique<CoordinatorServer>(options);
    experiments_ = v1::Experiments::NewStub(rpc::make_channel(server_->target()));
    workers_ = v1::Workers::NewStub(rpc::make_channel(server_->target()));
  }
  std::unique_ptr<FakeWorker> worker(v1::WorkerRole role, const std::string& data_address = "") {
    auto w = std::make_unique<FakeWorker>(server_->target(), role, data_address);
    const auto status = w->register_worker();
    EXPECT_TRUE(status.ok()) << status.error_message();
    w->start_heartbeats();
    return w;
  }
  std::vector<v1::Worker> list_workers(bool include_lost = true) {
    v1::ListWorkersRequest request;
    request.set_include_lost(include_lost);
    v1::ListWorkersResponse response;
    grpc::ClientContext context;
    EXPECT_TRUE(workers_->ListWorkers(with_deadline(context), request, &response).ok());
    return {response.workers().begin(), response.workers().end()};
  }
  v1::Worker worker_record(const std::string& id) {
    for (const auto& w : list_workers()) {
      if (w.worker_id() == id) return w;
    }
    ADD_FAILURE() << "no worker " << id;
    return {};
  }

  // A checkpoint-like archive at `relative` under the artifact root.
  std::string write_checkpoint(const std::string& relative) {
    const std::string path = server_->coordinator().artifacts().root().string() + "/" + relative;
    toda::data::write_file_atomically(path, toda::testing::checkpoint_like_zip());
    return path;
  }

  ScratchDir dir_{"workers_service"};
  std::unique_ptr<CoordinatorServer> server_;
  std::unique_ptr<v1::Experiments::Stub> experiments_;
  std::unique_ptr<v1::Workers::Stub> workers_;
};

v1::Artifact checkpoint(const std::string& uri, std::int64_t step, bool final = false) {
  v1::Artifact a;
  a.set_kind(v1::ARTIFACT_KIND_CHECKPOINT);
  a.set_uri(uri);
  a.set_step(step);
  a.set_final(final);
  return a;
}

TEST_F(WorkersServiceTest, TwoTrainersAndTwoAugmentersRunEveryStageToSucceeded) {
  const auto id = submit(*experiments_, kTinyConfig).experiment().id();
  std::vector<v1::ExperimentEvent> events;
  std::atomic<bool> watching{false};
  std::thread watcher([&] {
    v1::WatchExperimentRequest request;
    request.set_id(id);
    grpc::ClientContext context;
    with_deadline(context, 30000);
    auto reader = experiments_->WatchExperiment(&context, request);
    v1::ExperimentEvent ev;
    while (reader->Read(&ev)) {
      events.push_back(ev);
      watching = true;
    }
    EXPECT_TRUE(reader->Finish().ok());
  });
  while (!watching) std::this_thread::sleep_for(std::chrono::milliseconds(5));

  // One trainer is not a group of two: nothing is handed out.
  auto t1 = worker(v1::WORKER_ROLE_TRAINER);
  v1::GetAssignmentResponse none;
  ASSERT_TRUE(t1->get_assignment(&none, 200).ok());
  EXPECT_FALSE(none.has_assignment());
  EXPECT_EQ(get_experiment(*experiments_, id).state(), v1::EXPERIMENT_STATE_QUEUED);

  auto t2 = worker(v1::WORKER_ROLE_TRAINER);
  auto a1 = worker(v1::WORKER_ROLE_AUGMENTER, "127.0.0.1:7001");
  ASSERT_TRUE(t1->get_assignment(&none, 200).ok());
  EXPECT_FALSE(none.has_assignment());  // one augmenter short
  auto a2 = worker(v1::WORKER_ROLE_AUGMENTER, "127.0.0.1:7002");

  const std::vector<v1::Stage> stages = canonical_stages();
  for (std::size_t s = 0; s < stages.size(); ++s) {
    const v1::Stage stage = stages[s];
    SCOPED_TRACE(stage_name(stage));
    const auto r0 = t1->take_assignment();
    const auto r1 = t2->take_assignment();
    const auto g0 = a1->take_assignment();
    const auto g1 = a2->take_assignment();
    for (const auto* a : {&r0, &r1, &g0, &g1}) {
      EXPECT_EQ(a->experiment_id(), id);
      EXPECT_EQ(a->stage(), stage);
      EXPECT_EQ(a->generation(), 0);
      EXPECT_EQ(a->world_size(), 2);
      EXPECT_EQ(a->augmenters(), 2);
      EXPECT_EQ(a->rendezvous().prefix(), group_prefix(id, stage_name(stage), 0));
      EXPECT_EQ(a->rendezvous().host(), "127.0.0.1");
      EXPECT_EQ(a->rendezvous().port(), r0.rendezvous().port());
      EXPECT_EQ(a->config_yaml(), kTinyConfig);
      EXPECT_EQ(a->output_dir(), server_->coordinator().artifacts().root().string() + "/" + id + "/" +
                                     stage_name(stage) + "/g0");
    }
    EXPECT_GT(r0.rendezvous().port(), 0);
    // Ranks, and the augmenter pairing: augmenter i streams to rank i.
    std::set<int> ranks = {r0.rank(), r1.rank()};
    EXPECT_EQ(ranks, (std::set<int>{0, 1}));
    const auto& rank0 = r0.rank() == 0 ? r0 : r1;
    ASSERT_EQ(rank0.augmenter_endpoints_size(), 1);
    const auto& aug0 = g0.rank() == 0 ? g0 : g1;
    const FakeWorker& aug0_worker = g0.rank() == 0 ? *a1 : *a2;
    EXPECT_EQ(rank0.augmenter_endpoints(0).worker_id(), aug0_worker.id());
    EXPECT_EQ(rank0.augmenter_endpoints(0).data_address(), g0.rank() == 0 ? "127.0.0.1:7001" : "127.0.0.1:7002");
    ASSERT_EQ(aug0.trainer_ranks_size(), 1);
    EXPECT_EQ(aug0.trainer_ranks(0), 0);
    // Asking again returns the same assignment.
    EXPECT_EQ(t1->take_assignment().assignment_id(), r0.assignment_id());
    // Inputs: the final checkpoint of every earlier stage.
    EXPECT_EQ(r0.inputs_size(), static_cast<int>(s));
    EXPECT_EQ(get_experiment(*experiments_, id).state(), state_of_stage(stage));

    // Rank 0 reports; its progress becomes the experiment's.
    FakeWorker& w0 = r0.rank() == 0 ? *t1 : *t2;
    FakeWorker& w1 = r0.rank() == 0 ? *t2 : *t1;
    const auto& r1st = r0.rank() == 0 ? r1 : r0;
    v1::ReportProgressResponse progress;
    ASSERT_TRUE(w0.report(rank0.assignment_id(), 5, 10, 1.5, &progress).ok());
    EXPECT_FALSE(progress.abort());
    const auto running = get_experiment(*experiments_, id);
    EXPECT_EQ(running.progress().step(), 5);
    EXPECT_EQ(running.progress().total_steps(), 10);
    EXPECT_EQ(running.progress().stage(), stage);
    EXPECT_DOUBLE_EQ(running.progress().loss(), 1.5);
    EXPECT_EQ(worker_record(w0.id()).state(), v1::WORKER_STATE_BUSY);

    std::vector<v1::ResultRow> results;
    if (stage == v1::STAGE_EVALUATE) {
      v1::ResultRow row;
      row.set_run("toda");
      row.set_split("target/val");
      row.set_object_class("car");
      row.set_ap(0.756);
      row.set_nds(0.685);
      row.set_closed_gap(0.9);
      results.push_back(row);
    }
    // Training stages: both ranks send their profile; the stage, attempt and
    // rank the coordinator stores are the assignment's, not what they claim.
    const bool training = stage == v1::STAGE_TARGETMIX || stage == v1::STAGE_ADVMIX;
    v1::StageProfile profile;
    profile.set_stage(v1::STAGE_EVALUATE);
    profile.set_rank(7);
    profile.set_wall_seconds(12.5 + static_cast<double>(s));
    (*profile.mutable_phase_seconds())["data_wait"] = 0.5;
    (*profile.mutable_phase_seconds())["forward"] = 4.0;
    profile.set_steps(10);
    profile.set_samples(40);
    profile.set_samples_per_second(3.2);
    profile.set_gpu_memory_peak_bytes(1 << 20);
    v1::CompleteAssignmentResponse done;
    ASSERT_TRUE(w1.complete(r1st.assignment_id(), true, &done, {}, {}, true, "", training ? &profile : nullptr).ok());
    EXPECT_TRUE(done.accepted());
    EXPECT_EQ(get_experiment(*experiments_, id).state(), state_of_stage(stage));  // rank 0 still running
    ASSERT_TRUE(w0.complete(rank0.assignment_id(), true, &done,
                            {checkpoint(std::string(stage_name(stage)) + "/final.pt", 10, true)}, results, true, "",
                            training ? &profile : nullptr)
                    .ok());
    EXPECT_TRUE(done.accepted());
    // The augmenters are told to stop; completing after that is ignored.
    for (auto* pair : {&g0, &g1}) {
      FakeWorker& aug = pair == &g0 ? *a1 : *a2;
      ASSERT_TRUE(aug.heartbeat().ok());
      EXPECT_TRUE(aug.aborts().count(pair->assignment_id())) << pair->assignment_id();
      ASSERT_TRUE(aug.complete(pair->assignment_id(), true, &done).ok());
      EXPECT_FALSE(done.accepted());
    }
  }
  watcher.join();

  const auto final_state = get_experiment(*experiments_, id);
  EXPECT_EQ(final_state.state(), v1::EXPERIMENT_STATE_SUCCEEDED);
  EXPECT_EQ(final_state.attempt_status(), v1::ATTEMPT_STATUS_SUCCEEDED);
  v1::GetResultsRequest request;
  request.set_id(id);
  v1::GetResultsResponse results;
  grpc::ClientContext context;
  ASSERT_TRUE(experiments_->GetResults(with_deadline(context), request, &results).ok());
  ASSERT_EQ(results.rows_size(), 1);
  EXPECT_EQ(results.rows(0).run(), "toda");
  EXPECT_DOUBLE_EQ(results.rows(0).ap(), 0.756);
  EXPECT_TRUE(results.rows(0).has_nds());
  EXPECT_EQ(results.state(), v1::EXPERIMENT_STATE_SUCCEEDED);
  // Two training stages x two ranks, in completion order (rank 1 first).
  ASSERT_EQ(results.profiles_size(), 4);
  const std::vector<std::pair<v1::Stage, int>> expected_profiles = {
      {v1::STAGE_TARGETMIX, 1}, {v1::STAGE_TARGETMIX, 0}, {v1::STAGE_ADVMIX, 1}, {v1::STAGE_ADVMIX, 0}};
  for (int i = 0; i < 4; ++i) {
    const auto& p = results.profiles(i);
    EXPECT_EQ(p.stage(), expected_profiles[static_cast<std::size_t>(i)].first) << i;
    EXPECT_EQ(p.rank(), expected_profiles[static_cast<std::size_t>(i)].second) << i;
    EXPECT_EQ(p.generation(), 0);
    EXPECT_DOUBLE_EQ(p.phase_seconds().at("forward"), 4.0);
    EXPECT_EQ(p.samples(), 40);
  }
  EXPECT_DOUBLE_EQ(results.profiles(0).wall_seconds(), 12.5);
  EXPECT_DOUBLE_EQ(results.profiles(2).wall_seconds(), 14.5);

  // Events: snapshot, then the state changes in order with progress inside each stage.
  ASSERT_FALSE(events.empty());
  EXPECT_TRUE(events.front().has_snapshot());
  std::vector<v1::ExperimentState> states;
  int progress_events = 0;
  for (std::size_t i = 1; i < events.size(); ++i) {
    EXPECT_GT(events[i].sequence(), events[i - 1].sequence());
    if (events[i].has_state_change()) states.push_back(events[i].state_change().to_state());
    if (events[i].has_progress()) {
      ++progress_events;
      EXPECT_EQ(stage_of_state(states.back()), events[i].progress().stage());
    }
  }
  std::vector<v1::ExperimentState> expected = {v1::EXPERIMENT_STATE_TARGETMIX, v1::EXPERIMENT_STATE_PSEUDO_LABEL,
                                               v1::EXPERIMENT_STATE_ADVMIX, v1::EXPERIMENT_STATE_EVALUATE,
                                               v1::EXPERIMENT_STATE_SUCCEEDED};
  EXPECT_EQ(events.front().snapshot().state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(states, expected);
  EXPECT_EQ(progress_events, 4);
  for (const auto& w : list_workers()) EXPECT_EQ(w.state(), v1::WORKER_STATE_IDLE) << w.worker_id();
}

TEST_F(WorkersServiceTest, LostWorkerRequeuesTheGroupWithTheNextGeneration) {
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 2, augmenters: 0}\n").experiment().id();
  auto t1 = worker(v1::WORKER_ROLE_TRAINER);
  auto t2 = worker(v1::WORKER_ROLE_TRAINER);
  const auto a1 = t1->take_assignment();
  const auto a2 = t2->take_assignment();
  EXPECT_EQ(a1.rendezvous().prefix(), id + "/targetmix/g0/");
  write_checkpoint("ckpt-40.pt");  // a retry resumes only from a checkpoint that verifies
  v1::ReportProgressResponse progress;
  ASSERT_TRUE(t1->report(a1.assignment_id(), 40, 100, 0.9, &progress, {checkpoint("ckpt-40.pt", 40)}).ok());

  t2->stop_heartbeats();  // t2 goes silent
  const auto requeued = wait_for(*experiments_, id, [](const v1::Experiment& e) { return e.generation() == 1; });
  ASSERT_EQ(requeued.generation(), 1);
  EXPECT_EQ(requeued.state(), v1::EXPERIMENT_STATE_TARGETMIX);
  EXPECT_EQ(requeued.attempt_status(), v1::ATTEMPT_STATUS_PENDING);
  EXPECT_EQ(worker_record(t2->id()).state(), v1::WORKER_STATE_LOST);
  // The survivor is told to stop; the lost one must register again.
  ASSERT_TRUE(t1->heartbeat().ok());
  EXPECT_TRUE(t1->aborts().count(a1.assignment_id()));
  EXPECT_EQ(t2->heartbeat().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  ASSERT_TRUE(t1->report(a1.assignment_id(), 41, 100, 0.9, &progress).ok());
  EXPECT_TRUE(progress.abort());

  // A fresh trainer joins; the survivor asks for work: generation 1 starts,
  // resuming from the checkpoint the failed attempt registered.
  auto t3 = worker(v1::WORKER_ROLE_TRAINER);
  const auto b1 = t1->take_assignment();
  const auto b3 = t3->take_assignment();
  for (const auto* b : {&b1, &b3}) {
    EXPECT_EQ(b->generation(), 1);
    EXPECT_EQ(b->rendezvous().prefix(), id + "/targetmix/g1/");
    EXPECT_EQ(b->start_step(), 40);
    ASSERT_EQ(b->inputs_size(), 1);
    EXPECT_EQ(b->inputs(0).uri(), server_->coordinator().artifacts().root().string() + "/ckpt-40.pt");
  }
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(t1->complete(b1.assignment_id(), true, &done).ok());
  ASSERT_TRUE(t3->complete(b3.assignment_id(), true, &done).ok());
  EXPECT_EQ(get_experiment(*experiments_, id).state(), v1::EXPERIMENT_STATE_SUCCEEDED);

  // The lost worker re-registers under its id with the next generation.
  const std::string old_id = t2->id();
  ASSERT_TRUE(t2->register_worker(old_id).ok());
  EXPECT_EQ(t2->id(), old_id);
  EXPECT_EQ(t2->generation(), 1);
  EXPECT_EQ(t2->heartbeat(0).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_TRUE(t2->heartbeat().ok());
  EXPECT_EQ(worker_record(old_id).state(), v1::WORKER_STATE_IDLE);
}

TEST_F(WorkersServiceTest, BadWorkerCallsGetClearCodesAndChangeNothing) {
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n").experiment().id();
  auto t1 = worker(v1::WORKER_ROLE_TRAINER);
  auto other = worker(v1::WORKER_ROLE_TRAINER);
  const auto a = t1->take_assignment();
  const auto before_experiment = get_experiment(*experiments_, id).SerializeAsString();

  // Registration errors.
  for (const auto& [role, host, data] : std::vector<std::tuple<v1::WorkerRole, std::string, std::string>>{
           {v1::WORKER_ROLE_UNSPECIFIED, "h", ""}, {v1::WORKER_ROLE_TRAINER, "", ""},
           {v1::WORKER_ROLE_AUGMENTER, "h", ""}, {v1::WORKER_ROLE_AUGMENTER, "h", "no-port"}}) {
    v1::RegisterWorkerRequest request;
    request.set_role(role);
    request.set_host(host);
    request.set_data_address(data);
    v1::RegisterWorkerResponse response;
    grpc::ClientContext context;
    EXPECT_EQ(workers_->RegisterWorker(with_deadline(context), request, &response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    v1::RegisterWorkerRequest request;
    request.set_role(v1::WORKER_ROLE_TRAINER);
    request.set_host("h");
    request.set_worker_id("trainer-9999");
    v1::RegisterWorkerResponse response;
    grpc::ClientContext context;
    EXPECT_EQ(workers_->RegisterWorker(with_deadline(context), request, &response).error_code(),
              grpc::StatusCode::NOT_FOUND);
  }
  // Wrong generation, unknown worker.
  const auto wrong = t1->heartbeat(t1->generation() + 1);
  EXPECT_EQ(wrong.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(wrong.error_message().find("stale"), std::string::npos) << wrong.error_message();
  {
    v1::HeartbeatRequest request;
    request.set_worker_id("trainer-4242");
    v1::HeartbeatResponse response;
    grpc::ClientContext context;
    EXPECT_EQ(workers_->Heartbeat(with_deadline(context), request, &response).error_code(),
              grpc::StatusCode::NOT_FOUND);
  }
  // Bad progress, someone else's assignment, bad artifacts, bad results.
  v1::ReportProgressResponse progress;
  EXPECT_EQ(t1->report(a.assignment_id(), 1, 10, std::nan(""), &progress).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(t1->report(a.assignment_id(), -1, 10, 1.0, &progress).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(other->report(a.assignment_id(), 1, 10, 1.0, &progress).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(t1->report("exp-000001/targetmix/g7/trainer0", 1, 10, 1.0, &progress).error_code(),
            grpc::StatusCode::NOT_FOUND);
  v1::CompleteAssignmentResponse done;
  v1::Artifact bad_kind = checkpoint("x.pt", 1);
  bad_kind.set_kind(v1::ARTIFACT_KIND_UNSPECIFIED);
  EXPECT_EQ(t1->complete(a.assignment_id(), true, &done, {bad_kind}).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(t1->complete(a.assignment_id(), true, &done, {checkpoint("../../etc/passwd", 1)}).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::ResultRow bad_row;
  bad_row.set_run("toda");
  bad_row.set_ap(std::numeric_limits<double>::infinity());
  EXPECT_EQ(t1->complete(a.assignment_id(), true, &done, {}, {bad_row}).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  for (int bad = 0; bad < 4; ++bad) {
    v1::StageProfile profile;
    profile.set_wall_seconds(10);
    if (bad == 0) profile.set_wall_seconds(std::nan(""));
    if (bad == 1) (*profile.mutable_phase_seconds())["forward"] = -1;
    if (bad == 2) (*profile.mutable_phase_seconds())["bad name!"] = 1;
    if (bad == 3) profile.set_samples(-3);
    EXPECT_EQ(t1->complete(a.assignment_id(), true, &done, {}, {}, true, "", &profile).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT)
        << bad;
  }
  {
    v1::GetAssignmentRequest request;
    request.set_worker_id(t1->id());
    request.set_generation(t1->generation());
    request.set_wait_ms(-5);
    v1::GetAssignmentResponse response;
    grpc::ClientContext context;
    EXPECT_EQ(workers_->GetAssignment(with_deadline(context), request, &response).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }

  // Nothing moved: the same experiment, the same live assignment, the same lease.
  EXPECT_EQ(get_experiment(*experiments_, id).SerializeAsString(), before_experiment);
  EXPECT_EQ(t1->take_assignment().assignment_id(), a.assignment_id());
  EXPECT_EQ(worker_record(t1->id()).state(), v1::WORKER_STATE_BUSY);
  EXPECT_EQ(worker_record(t1->id()).generation(), 0);
  EXPECT_EQ(worker_record(other->id()).state(), v1::WORKER_STATE_IDLE);
}

TEST_F(WorkersServiceTest, FailuresRetryUpToMaxAttemptsThenFail) {
  const auto id =
      submit(*experiments_, "stages: [targetmix, evaluate]\nservice: {trainers: 1, augmenters: 0, max_attempts: 2}\n")
          .experiment()
          .id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  v1::CompleteAssignmentResponse done;
  auto a = t->take_assignment();
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done, {}, {}, true, "loss is NaN").ok());
  auto e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_TARGETMIX);
  EXPECT_EQ(e.generation(), 1);
  a = t->take_assignment();
  EXPECT_EQ(a.generation(), 1);
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done, {}, {}, true, "loss is NaN").ok());
  e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_FAILED);
  EXPECT_NE(e.error().find("loss is NaN"), std::string::npos) << e.error();
  EXPECT_NE(e.error().find("2 of 2"), std::string::npos) << e.error();

  // A failure marked not retryable fails the experiment at once.
  const auto id2 = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n").experiment().id();
  a = t->take_assignment();
  EXPECT_EQ(a.experiment_id(), id2);
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done, {}, {}, false, "bad config").ok());
  EXPECT_EQ(get_experiment(*experiments_, id2).state(), v1::EXPERIMENT_STATE_FAILED);
}

TEST_F(WorkersServiceTest, CancelStopsTheRunningGroup) {
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 1}\n").experiment().id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  auto g = worker(v1::WORKER_ROLE_AUGMENTER, "127.0.0.1:7100");
  const auto a = t->take_assignment();
  const auto b = g->take_assignment();
  v1::CancelExperimentRequest request;
  request.set_id(id);
  v1::Experiment cancelled;
  grpc::ClientContext context;
  ASSERT_TRUE(experiments_->CancelExperiment(with_deadline(context), request, &cancelled).ok());
  EXPECT_EQ(cancelled.state(), v1::EXPERIMENT_STATE_CANCELLED);
  v1::ReportProgressResponse progress;
  ASSERT_TRUE(t->report(a.assignment_id(), 3, 10, 1.0, &progress).ok());
  EXPECT_TRUE(progress.abort());
  ASSERT_TRUE(g->heartbeat().ok());
  EXPECT_TRUE(g->aborts().count(b.assignment_id()));
  EXPECT_EQ(worker_record(t->id()).state(), v1::WORKER_STATE_BUSY);  // until it acknowledges
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(t->complete(a.assignment_id(), true, &done).ok());
  EXPECT_FALSE(done.accepted());
  v1::GetAssignmentResponse none;
  ASSERT_TRUE(g->get_assignment(&none, 50).ok());  // acknowledges the abort
  EXPECT_FALSE(none.has_assignment());
  EXPECT_EQ(worker_record(t->id()).state(), v1::WORKER_STATE_IDLE);
  EXPECT_EQ(worker_record(g->id()).state(), v1::WORKER_STATE_IDLE);
  EXPECT_EQ(get_experiment(*experiments_, id).state(), v1::EXPERIMENT_STATE_CANCELLED);
}

TEST_F(WorkersServiceTest, RestartRequeuesTheRunningAttempt) {
  const int port = pick_free_port();
  server_.reset();
  start("127.0.0.1:" + std::to_string(port));
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n").experiment().id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  const auto a = t->take_assignment();
  EXPECT_EQ(a.generation(), 0);

  t->stop_heartbeats();
  server_->shutdown();
  server_.reset();
  start("127.0.0.1:" + std::to_string(port));

  const auto e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_TARGETMIX);
  EXPECT_EQ(e.generation(), 1);
  EXPECT_EQ(e.attempt_status(), v1::ATTEMPT_STATUS_PENDING);  // its only trainer still holds g0
  // The worker kept its registration across the restart; it learns that g0
  // is over and takes g1.
  ASSERT_TRUE(t->heartbeat().ok());
  EXPECT_TRUE(t->aborts().count(a.assignment_id()));
  t->start_heartbeats();
  const auto b = t->take_assignment();
  EXPECT_EQ(b.generation(), 1);
  EXPECT_EQ(b.rendezvous().prefix(), id + "/targetmix/g1/");
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(t->complete(b.assignment_id(), true, &done).ok());
  EXPECT_TRUE(done.accepted());
  EXPECT_EQ(get_experiment(*experiments_, id).state(), v1::EXPERIMENT_STATE_SUCCEEDED);
}

// A coordinator outage longer than a checkpoint interval loses nothing: the
// trainer's registrations queued while it was down (steps 5-7) are accepted
// after the restart although their attempt is over, and the retry resumes
// from step 7, not from the step 4 the coordinator knew before; the trainer
// stayed silent for longer than a lease and is not LOST (the restart grace).
TEST_F(WorkersServiceTest, CheckpointsQueuedDuringAnOutageAreRegisteredAndResumedFrom) {
  const int port = pick_free_port();
  server_.reset();
  start("127.0.0.1:" + std::to_string(port));
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n").experiment().id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  const auto a = t->take_assignment();
  v1::ReportProgressResponse progress;
  ASSERT_TRUE(t->report(a.assignment_id(), 4, 10, 0.9, &progress, {checkpoint(write_checkpoint("s4.pt"), 4)}).ok());

  // Written while the coordinator is down (the files, that is; the test
  // writes them first because it finds the artifact root through it).
  std::vector<v1::Artifact> queued;
  for (int step : {5, 6, 7}) queued.push_back(checkpoint(write_checkpoint("s" + std::to_string(step) + ".pt"), step));
  t->stop_heartbeats();
  server_->shutdown();
  server_.reset();
  start("127.0.0.1:" + std::to_string(port));
  // Longer than a lease (3 x 150 ms) without a word from the worker.
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  server_->coordinator().expire_leases();
  EXPECT_NE(worker_record(t->id()).state(), v1::WORKER_STATE_LOST);

  ASSERT_TRUE(t->report(a.assignment_id(), 7, 10, 0.8, &progress, queued).ok());
  EXPECT_TRUE(progress.abort());  // g0 ended with the restart
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done).ok());
  EXPECT_FALSE(done.accepted());
  t->start_heartbeats();
  const auto b = t->take_assignment();
  EXPECT_EQ(b.generation(), 1);
  EXPECT_EQ(b.start_step(), 7);
}

// A retry skips a registered checkpoint that is corrupt, truncated or gone,
// resumes from the newest valid one and says which it skipped and why.
TEST_F(WorkersServiceTest, ARetrySkipsDamagedCheckpointsAndNamesThem) {
  const auto id = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n").experiment().id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  const auto a = t->take_assignment();
  const std::string good = write_checkpoint("step_4.pt");
  const std::string bad = write_checkpoint("step_6.pt");
  std::string bytes = toda::data::read_whole_file(bad);
  bytes[bytes.size() / 2] ^= 0x01;
  toda::data::write_file_atomically(bad, bytes);
  v1::ReportProgressResponse progress;
  ASSERT_TRUE(t->report(a.assignment_id(), 6, 10, 0.9, &progress,
                        {checkpoint(good, 4), checkpoint(bad, 6), checkpoint("step_5.pt", 5)})
                  .ok());
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done).ok());
  const auto b = t->take_assignment();
  EXPECT_EQ(b.generation(), 1);
  EXPECT_EQ(b.start_step(), 4);
  std::string reasons;
  CoordinatorStore store(dir_.path + "/coordinator.db");  // a second reader of the live database
  for (const auto& ev : store.events_after(id, 0, 1000)) {
    if (ev.has_attempt()) reasons += ev.attempt().reason() + "\n";
  }
  EXPECT_NE(reasons.find("checkpoint of step 6 skipped: " + bad + ": damaged checkpoint archive"), std::string::npos)
      << reasons;
  EXPECT_NE(reasons.find("checkpoint of step 5 skipped"), std::string::npos) << reasons;
}

grpc::Status resume(v1::Experiments::Stub& stub, const std::string& id, v1::Experiment* out = nullptr) {
  v1::ResumeExperimentRequest request;
  request.set_id(id);
  request.set_reason("fixed the node");
  v1::Experiment e;
  grpc::ClientContext context;
  const auto status = stub.ResumeExperiment(with_deadline(context), request, &e);
  if (out) *out = e;
  return status;
}

// `toda resume`: a FAILED experiment continues in the stage it failed in,
// from that stage's newest registered checkpoint, with fresh attempts, and
// runs to SUCCEEDED; the stages that had succeeded are not run again.
TEST_F(WorkersServiceTest, AFailedExperimentResumesFromItsNewestCheckpointToSucceeded) {
  const auto id =
      submit(*experiments_, "stages: [targetmix, pseudo_label, evaluate]\n"
                            "service: {trainers: 1, augmenters: 0, max_attempts: 1}\n")
          .experiment()
          .id();
  auto t = worker(v1::WORKER_ROLE_TRAINER);
  v1::CompleteAssignmentResponse done;
  auto a = t->take_assignment();
  ASSERT_TRUE(t->complete(a.assignment_id(), true, &done, {checkpoint("targetmix/final.pt", 10, true)}).ok());
  a = t->take_assignment();
  ASSERT_EQ(a.stage(), v1::STAGE_PSEUDO_LABEL);
  v1::ReportProgressResponse progress;
  ASSERT_TRUE(t->report(a.assignment_id(), 6, 10, 0.9, &progress, {checkpoint(write_checkpoint("pl_6.pt"), 6)}).ok());
  ASSERT_TRUE(t->complete(a.assignment_id(), false, &done, {}, {}, true, "node gpu3 fell off the bus").ok());
  auto e = get_experiment(*experiments_, id);
  ASSERT_EQ(e.state(), v1::EXPERIMENT_STATE_FAILED);
  // Nothing to resume for a live or finished experiment, nor for a stranger id.
  v1::Experiment resumed;
  EXPECT_EQ(resume(*experiments_, "exp-424242").error_code(), grpc::StatusCode::NOT_FOUND);

  ASSERT_TRUE(resume(*experiments_, id, &resumed).ok());
  EXPECT_EQ(resumed.state(), v1::EXPERIMENT_STATE_PSEUDO_LABEL);
  EXPECT_EQ(resumed.current_stage(), v1::STAGE_PSEUDO_LABEL);
  EXPECT_EQ(resumed.generation(), 1);
  EXPECT_TRUE(resumed.error().empty()) << resumed.error();
  EXPECT_EQ(resume(*experiments_, id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);  // live now
  const auto b = t->take_assignment();
  EXPECT_EQ(b.stage(), v1::STAGE_PSEUDO_LABEL);
  EXPECT_EQ(b.generation(), 1);
  EXPECT_EQ(b.start_step(), 6);  // the checkpoint of the failed attempt
  ASSERT_EQ(b.inputs_size(), 2);  // the teacher of the stage that had succeeded, the failed attempt's checkpoint
  EXPECT_EQ(b.inputs(0).stage(), v1::STAGE_TARGETMIX);
  // max_attempts is 1: a resumed stage gets fresh attempts, so this one counts
  // alone; it succeeds, and so does evaluate.
  ASSERT_TRUE(t->complete(b.assignment_id(), true, &done, {checkpoint("pseudo_label/final.pt", 10, true)}).ok());
  const auto c = t->take_assignment();
  EXPECT_EQ(c.stage(), v1::STAGE_EVALUATE);
  ASSERT_TRUE(t->complete(c.assignment_id(), true, &done).ok());
  e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_SUCCEEDED);
  EXPECT_EQ(resume(*experiments_, id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  // Every attempt is kept with its reason: the failure before the resume too.
  ASSERT_EQ(e.attempts_size(), 4);
  EXPECT_EQ(e.attempts(1).stage(), v1::STAGE_PSEUDO_LABEL);
  EXPECT_EQ(e.attempts(1).status(), v1::ATTEMPT_STATUS_FAILED);
  EXPECT_NE(e.attempts(1).error().find("node gpu3 fell off the bus"), std::string::npos) << e.attempts(1).error();
  EXPECT_EQ(e.attempts(2).generation(), 1);
  EXPECT_EQ(e.attempts(2).start_step(), 6);
  EXPECT_EQ(e.attempts(2).status(), v1::ATTEMPT_STATUS_SUCCEEDED);

  // A cancelled experiment resumes too; one cancelled before it started goes
  // back to QUEUED.
  const auto queued = submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 2, augmenters: 0}\n").experiment().id();
  v1::CancelExperimentRequest cancel;
  cancel.set_id(queued);
  v1::Experiment cancelled;
  grpc::ClientContext context;
  ASSERT_TRUE(experiments_->CancelExperiment(with_deadline(context), cancel, &cancelled).ok());
  ASSERT_TRUE(resume(*experiments_, queued, &resumed).ok());
  EXPECT_EQ(resumed.state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(resumed.generation(), 1);
  EXPECT_EQ(resumed.attempt_status(), v1::ATTEMPT_STATUS_PENDING);
}

// Every attempt's failure reason is stored and returned (not only the last
// error), and a waiting experiment says what it waits for.
TEST_F(WorkersServiceTest, EveryAttemptKeepsItsFailureAndAWaitingExperimentSaysWhy) {
  const auto id =
      submit(*experiments_, "stages: [targetmix]\nservice: {trainers: 2, augmenters: 1, max_attempts: 3}\n")
          .experiment()
          .id();
  auto e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.waiting_reason(), "waiting for 2 trainers, 0 idle of 0 registered; 1 augmenter, 0 idle of 0 registered");
  auto t1 = worker(v1::WORKER_ROLE_TRAINER);
  e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.waiting_reason(), "waiting for 2 trainers, 1 idle of 1 registered; 1 augmenter, 0 idle of 0 registered");
  auto g = worker(v1::WORKER_ROLE_AUGMENTER, "127.0.0.1:7200");
  e = get_experiment(*experiments_, id);
  EXPECT_EQ(e.waiting_reason(), "waiting for 2 trainers, 1 idle of 1 registered");
  auto t2 = worker(v1::WORKER_ROLE_TRAINER);
  v1::CompleteAssignmentResponse done;
  for (const char* why : {"first: CUDA error: an illegal memory access", "second: Gloo connection closed"}) {
    const auto a = t1->take_assignment();
    const auto b = t2->take_assignment();
    g->take_assignment();
    EXPECT_TRUE(get_experiment(*experiments_, id).waiting_reason().empty());  // running
    ASSERT_TRUE(t1->complete(a.assignment_id(), false, &done, {}, {}, true, why).ok());
    ASSERT_TRUE(t2->complete(b.assignment_id(), false, &done).ok());
    v1::GetAssignmentResponse none;
    ASSERT_TRUE(g->get_assignment(&none, 50).ok());  // acknowledges the abort
  }
  e = get_experiment(*experiments_, id);
  ASSERT_EQ(e.attempts_size(), 3);
  EXPECT_NE(e.attempts(0).error().find("first: CUDA error"), std::string::npos) << e.attempts(0).error();
  EXPECT_NE(e.attempts(1).error().find("second: Gloo"), std::string::npos) << e.attempts(1).error();
  EXPECT_EQ(e.attempts(2).generation(), 2);
  EXPECT_GT(e.attempts(0).started_unix_ms(), 0);
  EXPECT_GT(e.attempts(0).ended_unix_ms(), 0);
}

}  // namespace
}  // namespace toda::server
