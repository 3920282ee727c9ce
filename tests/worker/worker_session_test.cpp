// WorkerSession against a real coordinator on loopback: registration, the
// heartbeat thread, the assignment flow, a lost lease (another registration
// under the same id bumps the generation) aborting the assignment, a clear
// error when nothing listens, checkpoint registrations that survive a
// coordinator outage, the retry backoff of the workers' loops, and the log
// lines a LogShipper sends (bounded queue, lines between assignments left
// out), read back with StreamLogs.
#include "worker/worker_session.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <set>
#include <thread>

#include "augment/data/file_io.h"
#include "proto/rpc_host.h"
#include "server/coordinator_server.h"
#include "server/rendezvous.h"
#include "toda/v1/experiments.grpc.pb.h"
#include "tests/data/zip_fixture.h"
#include "tests/worker/worker_test_support.h"
#include "worker/log_shipper.h"
#include "worker/retry_backoff.h"
#include "worker/worker_metrics.h"

namespace toda::worker {
namespace {

using testing::ScratchDir;

server::CoordinatorServerOptions loopback(const ScratchDir& dir) {
  server::CoordinatorServerOptions o;
  o.listen = "127.0.0.1:0";
  o.coordinator.db_path = dir.file("coordinator.db");
  o.coordinator.artifact_root = dir.file("artifacts");
  o.coordinator.heartbeat_interval = std::chrono::milliseconds(100);
  o.coordinator.missed_heartbeats = 5;
  return o;
}

WorkerRegistration trainer() {
  WorkerRegistration r;
  r.role = v1::WORKER_ROLE_TRAINER;
  r.resources.set_cpus(1);
  return r;
}

std::string submit_one_stage(const std::string& target) {
  auto stub = v1::Experiments::NewStub(rpc::make_channel(target));
  v1::SubmitExperimentRequest request;
  request.set_config_yaml("name: s\nstages: [targetmix]\nservice: {trainers: 1, augmenters: 0}\n");
  v1::SubmitExperimentResponse response;
  grpc::ClientContext context;
  const auto status = stub->SubmitExperiment(&context, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response.experiment().id();
}

v1::Experiment get(const std::string& target, const std::string& id) {
  auto stub = v1::Experiments::NewStub(rpc::make_channel(target));
  v1::GetExperimentRequest request;
  request.set_id(id);
  v1::Experiment response;
  grpc::ClientContext context;
  EXPECT_TRUE(stub->GetExperiment(&context, request, &response).ok());
  return response;
}

TEST(WorkerSession, RunsAnAssignmentToCompletion) {
  ScratchDir dir("session_ok");
  server::CoordinatorServer coordinator(loopback(dir));
  WorkerSession session(coordinator.target(), trainer());
  EXPECT_FALSE(session.worker_id().empty());
  EXPECT_EQ(session.generation(), 0);
  EXPECT_FALSE(session.next_assignment(std::chrono::milliseconds(0)).has_value());

  const std::string id = submit_one_stage(coordinator.target());
  const auto assignment = session.next_assignment(std::chrono::milliseconds(5000));
  ASSERT_TRUE(assignment.has_value());
  EXPECT_EQ(assignment->experiment_id(), id);
  EXPECT_EQ(assignment->stage(), v1::STAGE_TARGETMIX);
  EXPECT_EQ(assignment->world_size(), 1);
  // Heartbeats keep the lease alive well past missed_heartbeats intervals.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  v1::StageProgress progress;
  progress.set_step(3);
  progress.set_total_steps(10);
  progress.set_loss(0.5);
  EXPECT_TRUE(session.report_progress(assignment->assignment_id(), progress, {{"toda_loss", 0.5}}));
  EXPECT_FALSE(session.aborted(assignment->assignment_id()));
  EXPECT_TRUE(session.complete(assignment->assignment_id(), true, "", true));
  EXPECT_EQ(get(coordinator.target(), id).state(), v1::EXPERIMENT_STATE_SUCCEEDED);
  session.stop();
  session.stop();  // idempotent
}

TEST(WorkerSession, AWrongGenerationAbortsTheAssignment) {
  ScratchDir dir("session_lost");
  server::CoordinatorServer coordinator(loopback(dir));
  WorkerSession session(coordinator.target(), trainer());
  submit_one_stage(coordinator.target());
  const auto assignment = session.next_assignment(std::chrono::milliseconds(5000));
  ASSERT_TRUE(assignment.has_value());

  // Someone re-registers under this worker's id: our generation is stale.
  auto stub = v1::Workers::NewStub(rpc::make_channel(coordinator.target()));
  v1::RegisterWorkerRequest again;
  again.set_role(v1::WORKER_ROLE_TRAINER);
  again.set_host("127.0.0.1");
  again.set_worker_id(session.worker_id());
  v1::RegisterWorkerResponse response;
  grpc::ClientContext context;
  ASSERT_TRUE(stub->RegisterWorker(&context, again, &response).ok());
  ASSERT_EQ(response.generation(), 1);

  for (int i = 0; i < 50 && !session.lease_lost(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_TRUE(session.lease_lost());
  EXPECT_TRUE(session.aborted(assignment->assignment_id()));
  EXPECT_FALSE(session.report_progress(assignment->assignment_id(), v1::StageProgress{}));
  EXPECT_FALSE(session.complete(assignment->assignment_id(), true, "", true));
  session.register_again();
  EXPECT_FALSE(session.lease_lost());
  EXPECT_EQ(session.generation(), 2);
}

TEST(WorkerSession, AnUnreachableCoordinatorIsAClearError) {
  const int port = server::pick_free_port();
  try {
    WorkerSession session("127.0.0.1:" + std::to_string(port), trainer(), std::chrono::milliseconds(300));
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot reach the coordinator at 127.0.0.1:"), std::string::npos) << e.what();
  }
  EXPECT_THROW(WorkerSession("127.0.0.1:1", WorkerRegistration{}), std::invalid_argument);
}

v1::Artifact checkpoint_at(const std::string& path, std::int64_t step) {
  toda::data::write_file_atomically(path, toda::testing::checkpoint_like_zip());
  v1::Artifact a;
  a.set_kind(v1::ARTIFACT_KIND_CHECKPOINT);
  a.set_uri(path);
  a.set_step(step);
  return a;
}

// The coordinator is down for longer than its lease and a checkpoint
// interval: the registrations made meanwhile are kept, delivered once it is
// back (their attempt ended with the restart), the session keeps its lease,
// and the retry resumes from the newest of them.
TEST(WorkerSession, CheckpointRegistrationsSurviveACoordinatorOutage) {
  ScratchDir dir("session_outage");
  auto options = loopback(dir);
  options.listen = "127.0.0.1:" + std::to_string(server::pick_free_port());
  auto coordinator = std::make_unique<server::CoordinatorServer>(options);
  WorkerSession session(coordinator->target(), trainer());
  submit_one_stage(coordinator->target());
  const auto a = session.next_assignment(std::chrono::milliseconds(5000));
  ASSERT_TRUE(a.has_value());
  v1::StageProgress progress;
  progress.set_total_steps(10);
  progress.set_step(4);
  ASSERT_TRUE(session.report_progress(a->assignment_id(), progress, {}, {checkpoint_at(dir.file("s4.pt"), 4)}));
  EXPECT_TRUE(session.undelivered(a->assignment_id()).empty());

  coordinator->shutdown();
  coordinator.reset();
  for (int step : {5, 6}) {
    progress.set_step(step);
    EXPECT_TRUE(session.report_progress(a->assignment_id(), progress, {},
                                        {checkpoint_at(dir.file("s" + std::to_string(step) + ".pt"), step)}));
  }
  EXPECT_EQ(session.undelivered(a->assignment_id()).size(), 2u);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // 3 leases of 500 ms
  coordinator = std::make_unique<server::CoordinatorServer>(options);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // longer than a lease, again
  EXPECT_FALSE(session.lease_lost());

  progress.set_step(7);
  EXPECT_FALSE(session.report_progress(a->assignment_id(), progress, {}, {checkpoint_at(dir.file("s7.pt"), 7)}));
  EXPECT_TRUE(session.aborted(a->assignment_id()));  // g0 ended with the restart
  EXPECT_TRUE(session.undelivered(a->assignment_id()).empty());
  EXPECT_FALSE(session.complete(a->assignment_id(), false, "stopped", true));
  const auto b = session.next_assignment(std::chrono::milliseconds(5000));
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->generation(), 1);
  EXPECT_EQ(b->start_step(), 7);
  session.stop();
}

// An idle worker whose coordinator went away backs off instead of spinning
// on failed polls.
TEST(WorkerSession, AnIdleWorkerBacksOffWhileTheCoordinatorIsDown) {
  ScratchDir dir("session_backoff");
  auto coordinator = std::make_unique<server::CoordinatorServer>(loopback(dir));
  WorkerSession session(coordinator->target(), trainer());
  coordinator->shutdown();
  coordinator.reset();
  std::atomic<int> checks{0};
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  BackoffPolicy policy;
  policy.initial = std::chrono::milliseconds(100);
  policy.max = std::chrono::milliseconds(800);
  serve_assignments(
      session, "trainer",
      [&] {
        ++checks;
        return std::chrono::steady_clock::now() > until;
      },
      0, [](const v1::Assignment&) { ADD_FAILURE() << "no assignment can come"; }, policy);
  // Each wait checks the stop request every 50 ms: about 40 checks in 2 s,
  // plus one per poll; a loop without backoff polls thousands of times.
  EXPECT_LT(checks.load(), 120);
  session.stop();
}

std::vector<v1::LogLine> stored_logs(const std::string& target, const std::string& id, std::int64_t* dropped) {
  auto stub = v1::Experiments::NewStub(rpc::make_channel(target));
  v1::StreamLogsRequest request;
  request.set_id(id);
  grpc::ClientContext context;
  auto reader = stub->StreamLogs(&context, request);
  std::vector<v1::LogLine> lines;
  v1::LogBatch batch;
  while (reader->Read(&batch)) {
    lines.insert(lines.end(), batch.lines().begin(), batch.lines().end());
    *dropped = batch.dropped_lines();
  }
  EXPECT_TRUE(reader->Finish().ok());
  return lines;
}

TEST(LogShipper, SendsTheAssignmentsLinesAndCountsWhatItDrops) {
  ScratchDir dir("log_shipper");
  server::CoordinatorServer coordinator(loopback(dir));
  WorkerSession session(coordinator.target(), trainer());
  const std::string id = submit_one_stage(coordinator.target());
  const auto assignment = session.next_assignment(std::chrono::milliseconds(5000));
  ASSERT_TRUE(assignment.has_value());
  auto logger = std::make_shared<spdlog::logger>("shipped", std::make_shared<spdlog::sinks::null_sink_mt>());
  logger->set_level(spdlog::level::debug);
  {
    LogShipperOptions options;
    options.max_queued_lines = 4;
    options.flush_interval = std::chrono::hours(1);  // only flush() and the destructor send
    LogShipper shipper(session, options, logger);
    logger->info("between assignments: not sent");
    shipper.set_assignment(assignment->assignment_id());
    logger->info("epoch {} of {}", 1, 2);
    logger->warn("slow data");
    logger->debug("detail");
    logger->error("bad batch");
    logger->info("over the bound: dropped");
    EXPECT_EQ(shipper.dropped(), 1);
    shipper.flush();
    shipper.set_assignment("");
    logger->info("after it: not sent");
    shipper.set_assignment(assignment->assignment_id());
    logger->info("sent by the destructor");
  }
  std::int64_t dropped = 0;
  const auto lines = stored_logs(coordinator.target(), id, &dropped);
  std::vector<std::string> texts, levels;
  for (const auto& l : lines) {
    texts.push_back(l.text());
    levels.push_back(l.level());
    EXPECT_EQ(l.worker_id(), session.worker_id());
    EXPECT_EQ(l.stage(), v1::STAGE_TARGETMIX);
    EXPECT_EQ(l.role(), "trainer");
    EXPECT_EQ(l.rank(), 0);
    EXPECT_GT(l.time_unix_ms(), 0);
  }
  EXPECT_EQ(texts, (std::vector<std::string>{"epoch 1 of 2", "slow data", "detail", "bad batch",
                                             "sent by the destructor"}));
  EXPECT_EQ(levels, (std::vector<std::string>{"info", "warning", "debug", "error", "info"}));
  EXPECT_EQ(dropped, 1);
  logger->info("after the shipper: the sink stays, inert");
  session.stop();
}

TEST(WorkerMetrics, SeriesFollowTheAssignmentAndKeepAtMostTwoSets) {
  TrainerMetrics m;
  auto text = m.exported.text();
  EXPECT_NE(text.find("toda_trainer_loss{experiment=\"\",rank=\"\",stage=\"\"} 0"), std::string::npos) << text;
  EXPECT_NE(text.find("process_resident_memory_bytes"), std::string::npos);
  EXPECT_NE(text.find("toda_build_info{"), std::string::npos);
  m.bind("exp-000007", v1::STAGE_TARGETMIX, 1);
  m.loss->Set(0.5);
  m.step_compute_seconds->Observe(0.2);
  m.phase(0).Increment(1);
  text = m.exported.text();
  EXPECT_NE(text.find("toda_trainer_loss{experiment=\"exp-000007\",rank=\"1\",stage=\"targetmix\"} 0.5"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("toda_trainer_step_compute_seconds_count{experiment=\"exp-000007\",rank=\"1\",stage=\"targetmix\"} 1"),
            std::string::npos);
  EXPECT_NE(text.find("phase=\"data_wait\""), std::string::npos);
  EXPECT_NE(text.find("experiment=\"\""), std::string::npos);  // the previous (unbound) ones stay one bind
  m.bind("exp-000008", v1::STAGE_ADVMIX, 0);
  text = m.exported.text();
  EXPECT_EQ(text.find("experiment=\"\""), std::string::npos) << text;  // the unbound series are gone
  EXPECT_NE(text.find("toda_trainer_loss{experiment=\"exp-000008\",rank=\"0\",stage=\"advmix\"} 0"), std::string::npos);
  EXPECT_NE(text.find("toda_trainer_loss{experiment=\"exp-000007\",rank=\"1\",stage=\"targetmix\"} 0.5"),
            std::string::npos);  // the previous assignment's, until the next one
  m.bind("exp-000009", v1::STAGE_EVALUATE, 0);
  text = m.exported.text();
  EXPECT_EQ(text.find("exp-000007"), std::string::npos) << text;
  EXPECT_NE(text.find("exp-000008"), std::string::npos);
  EXPECT_NE(text.find("toda_trainer_loss{experiment=\"exp-000009\",rank=\"0\",stage=\"evaluate\"} 0"), std::string::npos);
  AugmenterMetrics a;
  a.bind("exp-000008", v1::STAGE_ADVMIX, 2);
  a.batches->Increment();
  {
    const OpenStream open(&a);
    EXPECT_NE(a.exported.text().find("toda_rpc_open_streams{method=\"StreamBatches\",service=\"toda.v1.DataPlane\"} 1"),
              std::string::npos);
  }
  EXPECT_NE(a.exported.text().find("toda_rpc_open_streams{method=\"StreamBatches\",service=\"toda.v1.DataPlane\"} 0"),
            std::string::npos);
  EXPECT_NE(a.exported.text().find("toda_augmenter_batches_total{experiment=\"exp-000008\",rank=\"2\",stage=\"advmix\"} 1"),
            std::string::npos);
}

TEST(RetryBackoff, GrowsExponentiallyWithJitterUpToTheCap) {
  BackoffPolicy policy;
  policy.initial = std::chrono::milliseconds(100);
  policy.max = std::chrono::milliseconds(1000);
  policy.multiplier = 2.0;
  RetryBackoff backoff(policy, 7);
  const std::vector<std::int64_t> ceilings = {100, 200, 400, 800, 1000, 1000};
  std::set<std::int64_t> drawn;
  for (std::size_t i = 0; i < ceilings.size(); ++i) {
    const auto wait = backoff.failure().count();
    EXPECT_EQ(backoff.ceiling(static_cast<int>(i) + 1).count(), ceilings[i]);
    EXPECT_GE(wait, ceilings[i] / 2) << i;
    EXPECT_LE(wait, ceilings[i]) << i;
    drawn.insert(wait);
  }
  EXPECT_GT(drawn.size(), 3u);  // jittered, not the bare ceilings
  backoff.success();
  EXPECT_LE(backoff.failure().count(), 100);
  // Two workers seeded apart draw apart.
  RetryBackoff a(policy, 1), b(policy, 2);
  int same = 0;
  for (int i = 0; i < 20; ++i) same += a.failure() == b.failure();
  EXPECT_LT(same, 10);
}

TEST(RateLimitedLog, OneLinePerIntervalWithTheCountOfTheOthers) {
  RateLimitedLog::Clock::time_point now{};
  RateLimitedLog log(std::chrono::seconds(10), [&] { return now; });
  EXPECT_EQ(log.admit("GetAssignment failed"), "GetAssignment failed");
  for (int i = 0; i < 15000; ++i) EXPECT_FALSE(log.admit("GetAssignment failed").has_value());
  now += std::chrono::seconds(9);
  EXPECT_FALSE(log.admit("GetAssignment failed").has_value());
  now += std::chrono::seconds(1);
  EXPECT_EQ(log.admit("GetAssignment failed"), "GetAssignment failed (15001 similar lines suppressed)");
  now += std::chrono::seconds(10);
  EXPECT_EQ(log.admit("x"), "x");
}

}  // namespace
}  // namespace toda::worker
