// WorkerSession against a real coordinator on loopback: registration, the
// heartbeat thread, the assignment flow, a lost lease (another registration
// under the same id bumps the generation) aborting the assignment, and a
// clear error when nothing listens.
#include "worker/worker_session.h"

#include <gtest/gtest.h>

#include <thread>

#include "proto/rpc_host.h"
#include "server/coordinator_server.h"
#include "server/rendezvous.h"
#include "toda/v1/experiments.grpc.pb.h"
#include "tests/worker/worker_test_support.h"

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

}  // namespace
}  // namespace toda::worker
