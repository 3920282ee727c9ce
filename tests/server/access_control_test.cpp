// Who may do what on a real coordinator over gRPC on loopback: bearer
// tokens mapped to principals and roles, experiment owners (a foreign
// cancel refused), the worker role, confined config paths, undecodable
// requests, the per-caller watch cap, and the owner column's migration.
#include "server/access_control.h"

#include <gtest/gtest.h>
#include <grpcpp/generic/generic_stub.h>

#include <fstream>
#include <future>

#include "server/coordinator_metrics.h"
#include "server/coordinator_store.h"
#include "server/sqlite_db.h"
#include "server_test_support.h"

namespace toda::server {
namespace {

using namespace testing_support;

std::string principals_yaml() {
  return "principals:\n"
         "  - {name: alice, roles: [user], token_sha256: " + sha256_hex("alice-token") + "}\n"
         "  - {name: bob, roles: [user], token_sha256: " + sha256_hex("bob-token") + "}\n"
         "  - {name: pool, roles: [worker], token_sha256: " + sha256_hex("worker-token") + "}\n"
         "  - {name: pool2, roles: [worker], token_sha256: " + sha256_hex("worker2-token") + "}\n"
         "  - {name: root, roles: [admin], token_sha256: " + sha256_hex("admin-token") + "}\n";
}

class AccessControlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::filesystem::create_directories(dir_.path + "/data");
    std::filesystem::create_directories(dir_.path + "/configs");
    std::ofstream(dir_.path + "/principals.yaml") << principals_yaml();
    start();
  }
  void start(int max_watches = 16) {
    auto options = loopback_options(dir_);
    options.principals_file = dir_.path + "/principals.yaml";
    options.max_watches_per_caller = max_watches;
    options.coordinator.paths.data_roots = {dir_.path + "/data"};
    options.coordinator.paths.config_root = dir_.path + "/configs";
    options.coordinator.paths.artifact_root = dir_.path + "/artifacts";
    // The configs here name paths only (and no files behind them): the stage
    // schema's check has its own tests (experiments_service_test.cpp).
    options.coordinator.check_stage_config = false;
    server_.reset();
    server_ = std::make_unique<CoordinatorServer>(options);
  }
  std::shared_ptr<grpc::Channel> channel(const std::string& token) {
    rpc::TransportSecurity security;
    security.bearer_token = token;
    return rpc::make_channel(server_->target(), security);
  }
  std::unique_ptr<v1::Experiments::Stub> experiments(const std::string& token) {
    return v1::Experiments::NewStub(channel(token));
  }
  std::unique_ptr<v1::Workers::Stub> workers(const std::string& token) { return v1::Workers::NewStub(channel(token)); }

  grpc::Status submit(const std::string& token, const std::string& config, v1::SubmitExperimentResponse* out = nullptr) {
    v1::SubmitExperimentRequest request;
    request.set_config_yaml(config);
    v1::SubmitExperimentResponse response;
    grpc::ClientContext context;
    const auto status = experiments(token)->SubmitExperiment(with_deadline(context), request, &response);
    if (out) *out = response;
    return status;
  }
  std::string submit_ok(const std::string& token) {
    v1::SubmitExperimentResponse response;
    const auto status = submit(token, kTinyConfig, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response.experiment().id();
  }
  grpc::Status get(const std::string& token, const std::string& id, v1::Experiment* out = nullptr) {
    v1::GetExperimentRequest request;
    request.set_id(id);
    v1::Experiment e;
    grpc::ClientContext context;
    const auto status = experiments(token)->GetExperiment(with_deadline(context), request, &e);
    if (out) *out = e;
    return status;
  }
  grpc::Status cancel(const std::string& token, const std::string& id) {
    v1::CancelExperimentRequest request;
    request.set_id(id);
    v1::Experiment e;
    grpc::ClientContext context;
    return experiments(token)->CancelExperiment(with_deadline(context), request, &e);
  }
  v1::ListExperimentsResponse list(const std::string& token) {
    v1::ListExperimentsResponse response;
    grpc::ClientContext context;
    const auto status = experiments(token)->ListExperiments(with_deadline(context), {}, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response;
  }
  grpc::Status register_worker(const std::string& token, v1::RegisterWorkerResponse* out = nullptr) {
    v1::RegisterWorkerRequest request;
    request.set_role(v1::WORKER_ROLE_TRAINER);
    request.set_host("10.9.9.9");
    request.mutable_resources()->set_gpus(8);
    v1::RegisterWorkerResponse response;
    grpc::ClientContext context;
    const auto status = workers(token)->RegisterWorker(with_deadline(context), request, &response);
    if (out) *out = response;
    return status;
  }
  int listed_workers() {
    v1::ListWorkersRequest request;
    request.set_include_lost(true);
    v1::ListWorkersResponse response;
    grpc::ClientContext context;
    EXPECT_TRUE(workers("admin-token")->ListWorkers(with_deadline(context), request, &response).ok());
    return response.workers_size();
  }
  // A call with raw request bytes, as a client that is not ours could send.
  grpc::Status raw_call(const std::string& method, const std::string& bytes) {
    grpc::GenericStub stub(channel("admin-token"));
    grpc::Slice slice(bytes);
    grpc::ByteBuffer request(&slice, 1);
    grpc::ByteBuffer response;
    grpc::ClientContext context;
    std::promise<grpc::Status> done;
    stub.UnaryCall(with_deadline(context), method, grpc::StubOptions(), &request, &response,
                   [&](grpc::Status status) { done.set_value(std::move(status)); });
    return done.get_future().get();
  }
  std::string config_with(const std::string& extra) { return std::string(kTinyConfig) + extra; }

  ScratchDir dir_{"access_control"};
  std::unique_ptr<CoordinatorServer> server_;
};

TEST_F(AccessControlTest, CallsWithoutKnownCredentialsAreUnauthenticated) {
  v1::ListExperimentsResponse response;
  {
    grpc::ClientContext context;
    EXPECT_EQ(experiments("")->ListExperiments(with_deadline(context), {}, &response).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    EXPECT_EQ(experiments("guessed-token")->ListExperiments(with_deadline(context), {}, &response).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  EXPECT_EQ(register_worker("").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(listed_workers(), 0);
}

TEST_F(AccessControlTest, ExperimentsRecordTheirOwnerAndUsersSeeOnlyTheirOwn) {
  v1::SubmitExperimentResponse submitted;
  ASSERT_TRUE(submit("alice-token", kTinyConfig, &submitted).ok());
  const std::string id = submitted.experiment().id();
  EXPECT_EQ(submitted.experiment().owner(), "alice");
  v1::Experiment e;
  ASSERT_TRUE(get("alice-token", id, &e).ok());
  EXPECT_EQ(e.owner(), "alice");
  EXPECT_EQ(get("bob-token", id).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(get("admin-token", id).ok());

  const std::string bobs = submit_ok("bob-token");
  const auto alice_list = list("alice-token");
  ASSERT_EQ(alice_list.experiments_size(), 1);
  EXPECT_EQ(alice_list.experiments(0).id(), id);
  EXPECT_EQ(list("admin-token").experiments_size(), 2);

  v1::GetResultsRequest request;
  request.set_id(bobs);
  v1::GetResultsResponse results;
  grpc::ClientContext context;
  EXPECT_EQ(experiments("alice-token")->GetResults(with_deadline(context), request, &results).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(AccessControlTest, AForeignCancelIsRefusedAndChangesNothing) {
  const std::string id = submit_ok("alice-token");
  const auto refused = cancel("bob-token", id);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(refused.error_message().find("alice"), std::string::npos) << refused.error_message();
  v1::Experiment e;
  ASSERT_TRUE(get("alice-token", id, &e).ok());
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_QUEUED);

  EXPECT_TRUE(cancel("alice-token", id).ok());
  const std::string second = submit_ok("bob-token");
  EXPECT_TRUE(cancel("admin-token", second).ok());  // an admin may cancel anyone's
}

// ResumeExperiment is the owner's (or an admin's): a foreign user is refused
// and the experiment stays as it was.
TEST_F(AccessControlTest, AForeignResumeIsRefusedAndChangesNothing) {
  const std::string id = submit_ok("alice-token");
  ASSERT_TRUE(cancel("alice-token", id).ok());
  auto resume = [&](const std::string& token) {
    v1::ResumeExperimentRequest request;
    request.set_id(id);
    v1::Experiment e;
    grpc::ClientContext context;
    return experiments(token)->ResumeExperiment(with_deadline(context), request, &e);
  };
  const auto refused = resume("bob-token");
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(refused.error_message().find("bob"), std::string::npos) << refused.error_message();
  EXPECT_EQ(resume("worker-token").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  v1::Experiment e;
  ASSERT_TRUE(get("alice-token", id, &e).ok());
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_CANCELLED);
  EXPECT_EQ(e.attempts_size(), 1);

  ASSERT_TRUE(resume("alice-token").ok());
  ASSERT_TRUE(get("alice-token", id, &e).ok());
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_QUEUED);
  ASSERT_TRUE(cancel("alice-token", id).ok());
  EXPECT_TRUE(resume("admin-token").ok());  // an admin may resume anyone's
}

// retry, resubmit, delete, artifacts, downloads and logs: the owner or an
// admin only; a refusal changes nothing and sends no byte of a file.
TEST_F(AccessControlTest, TheToolboxVerbsAreTheOwnersAndTheAdminsOnly) {
  const std::string id = submit_ok("alice-token");
  ASSERT_TRUE(cancel("alice-token", id).ok());
  std::filesystem::create_directories(dir_.path + "/artifacts/" + id + "/targetmix/g0");
  std::ofstream(dir_.path + "/artifacts/" + id + "/targetmix/g0/latest.pt") << "alice's weights";
  auto retry = [&](const std::string& token) {
    v1::RetryExperimentRequest request;
    request.set_id(id);
    v1::Experiment e;
    grpc::ClientContext context;
    return experiments(token)->RetryExperiment(with_deadline(context), request, &e);
  };
  auto resubmit = [&](const std::string& token, v1::SubmitExperimentResponse* out = nullptr) {
    v1::ResubmitExperimentRequest request;
    request.set_id(id);
    v1::SubmitExperimentResponse response;
    grpc::ClientContext context;
    const auto status = experiments(token)->ResubmitExperiment(with_deadline(context), request, &response);
    if (out) *out = response;
    return status;
  };
  auto remove = [&](const std::string& token) {
    v1::DeleteExperimentRequest request;
    request.set_id(id);
    v1::DeleteExperimentResponse response;
    grpc::ClientContext context;
    return experiments(token)->DeleteExperiment(with_deadline(context), request, &response);
  };
  auto artifacts = [&](const std::string& token) {
    v1::ListArtifactsRequest request;
    request.set_id(id);
    v1::ListArtifactsResponse response;
    grpc::ClientContext context;
    return experiments(token)->ListArtifacts(with_deadline(context), request, &response);
  };
  auto download = [&](const std::string& token, std::string* bytes) {
    v1::DownloadArtifactRequest request;
    request.set_id(id);
    request.set_path("targetmix/g0/latest.pt");
    grpc::ClientContext context;
    auto reader = experiments(token)->DownloadArtifact(with_deadline(context), request);
    v1::ArtifactChunk chunk;
    while (reader->Read(&chunk)) *bytes += chunk.data();
    return reader->Finish();
  };
  auto logs = [&](const std::string& token) {
    v1::StreamLogsRequest request;
    request.set_id(id);
    grpc::ClientContext context;
    auto reader = experiments(token)->StreamLogs(with_deadline(context), request);
    v1::LogBatch batch;
    while (reader->Read(&batch)) {
    }
    return reader->Finish();
  };
  for (const std::string token : {"bob-token", "worker-token"}) {
    EXPECT_EQ(retry(token).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    EXPECT_EQ(resubmit(token).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    EXPECT_EQ(remove(token).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    EXPECT_EQ(artifacts(token).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    std::string bytes;
    EXPECT_EQ(download(token, &bytes).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    EXPECT_TRUE(bytes.empty()) << token;
    EXPECT_EQ(logs(token).error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
  }
  EXPECT_EQ(retry("").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::Experiment e;
  ASSERT_TRUE(get("alice-token", id, &e).ok());
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_CANCELLED);
  EXPECT_EQ(list("admin-token").experiments_size(), 1);
  EXPECT_TRUE(std::filesystem::exists(dir_.path + "/artifacts/" + id + "/targetmix/g0/latest.pt"));

  EXPECT_TRUE(artifacts("alice-token").ok());
  std::string bytes;
  EXPECT_TRUE(download("alice-token", &bytes).ok());
  EXPECT_EQ(bytes, "alice's weights");
  EXPECT_TRUE(logs("alice-token").ok());
  // A resubmission belongs to whoever made it; bob cannot read alice's copy.
  v1::SubmitExperimentResponse copy;
  ASSERT_TRUE(resubmit("admin-token", &copy).ok());
  EXPECT_EQ(copy.experiment().owner(), "root");
  EXPECT_EQ(copy.experiment().resubmitted_from(), id);
  ASSERT_TRUE(resubmit("alice-token", &copy).ok());
  EXPECT_EQ(copy.experiment().owner(), "alice");
  EXPECT_EQ(get("bob-token", copy.experiment().id()).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  ASSERT_TRUE(retry("alice-token").ok());
  ASSERT_TRUE(cancel("admin-token", id).ok());
  EXPECT_TRUE(remove("admin-token").ok());  // an admin may delete anyone's
  EXPECT_EQ(get("alice-token", id).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_FALSE(std::filesystem::exists(dir_.path + "/artifacts/" + id));
}

TEST_F(AccessControlTest, EachRoleIsAllowedItsServiceAndRefusedTheOther) {
  // A worker may not use the Experiments service.
  EXPECT_EQ(submit("worker-token", kTinyConfig).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  // A user may not register a worker (the fake 8-GPU trainer), and nothing is listed.
  const auto refused = register_worker("alice-token");
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(refused.error_message().find("worker"), std::string::npos) << refused.error_message();
  EXPECT_EQ(listed_workers(), 0);
  // The worker role registers; an admin may too.
  v1::RegisterWorkerResponse registered;
  ASSERT_TRUE(register_worker("worker-token", &registered).ok());
  EXPECT_EQ(listed_workers(), 1);
  // Another worker principal may not speak for that worker.
  v1::HeartbeatRequest heartbeat;
  heartbeat.set_worker_id(registered.worker_id());
  heartbeat.set_generation(registered.generation());
  v1::HeartbeatResponse response;
  {
    grpc::ClientContext context;
    EXPECT_EQ(workers("worker2-token")->Heartbeat(with_deadline(context), heartbeat, &response).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  {
    grpc::ClientContext context;
    EXPECT_TRUE(workers("worker-token")->Heartbeat(with_deadline(context), heartbeat, &response).ok());
  }
  // Users may list workers; users and admins submit.
  v1::ListWorkersResponse listed;
  grpc::ClientContext context;
  EXPECT_TRUE(workers("alice-token")->ListWorkers(with_deadline(context), {}, &listed).ok());
  EXPECT_TRUE(submit("admin-token", kTinyConfig).ok());
}

TEST_F(AccessControlTest, ConfigPathsOutsideTheRootsAreRefusedAtSubmitWithTheirKey) {
  const std::string data = dir_.path + "/data";
  const std::string artifacts = dir_.path + "/artifacts";
  struct Case {
    std::string extra;
    std::string key;
  };
  const std::vector<Case> refused = {
      {"data:\n  source: {format: waymo, root: /etc, split: train}\n", "data.source.root"},
      {"data:\n  source: {format: waymo, root: " + data + "/../../x, split: train}\n", "data.source.root"},
      {"data:\n  t: {format: nuscenes, root: " + data + ", split: ../../../etc/passwd}\n", "data.t.split"},
      {"output_dir: /tmp/elsewhere/run\n", "output_dir"},
      {"output_dir: " + artifacts + "\n", "output_dir"},  // its default label split folder is the root's parent
      {"model: /etc/passwd\n", "model"},
      {"stage1: {pipeline: ../../outside.yaml}\n", "stage1.pipeline"},
      {"labels: {split_file: " + data + "/splits.json}\n", "labels.split_file"},  // a write into the data
  };
  for (const auto& c : refused) {
    const auto status = submit("alice-token", config_with(c.extra));
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.extra;
    EXPECT_NE(status.error_message().find("'" + c.key + "'"), std::string::npos) << status.error_message();
  }
  EXPECT_EQ(list("admin-token").experiments_size(), 0);  // nothing was queued

  const std::string allowed =
      "model: ../configs/models/tiny.yaml\n"
      "data:\n  source: {format: waymo, root: " + data + "/waymo, split: train}\n"
      "  t: {format: nuscenes, root: " + data + "/nusc, split: splits/val.txt}\n"
      "stage1: {pipeline: augment/stage1.yaml}\n"
      "output_dir: " + artifacts + "/mine/run\n";
  const auto status = submit("alice-token", config_with(allowed));
  EXPECT_TRUE(status.ok()) << status.error_message();
  // An override is a path like any other.
  v1::SubmitExperimentRequest request;
  request.set_config_yaml(config_with(allowed));
  request.add_overrides("data.source.root=/root");
  v1::SubmitExperimentResponse response;
  grpc::ClientContext context;
  const auto overridden = experiments("alice-token")->SubmitExperiment(with_deadline(context), request, &response);
  EXPECT_EQ(overridden.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(overridden.error_message().find("data.source.root"), std::string::npos);
}

TEST_F(AccessControlTest, UndecodableRequestsAreInvalidArgumentAndCounted) {
  const std::string garbage("\xff\xff\xff\xff", 4);
  const auto submit_status = raw_call("/toda.v1.Experiments/SubmitExperiment", garbage);
  EXPECT_EQ(submit_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(submit_status.error_message().find("SubmitExperiment"), std::string::npos)
      << submit_status.error_message();
  EXPECT_EQ(raw_call("/toda.v1.Workers/RegisterWorker", garbage).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // A decodable request still reaches its handler.
  v1::GetExperimentRequest unknown;
  unknown.set_id("exp-999999");
  EXPECT_EQ(raw_call("/toda.v1.Experiments/GetExperiment", unknown.SerializeAsString()).error_code(),
            grpc::StatusCode::NOT_FOUND);

  const std::string text = server_->metrics().text();
  EXPECT_NE(text.find("toda_rpc_requests_total{code=\"INVALID_ARGUMENT\",method=\"SubmitExperiment\"} 1"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("toda_rpc_requests_total{code=\"INVALID_ARGUMENT\",method=\"RegisterWorker\"} 1"),
            std::string::npos);
  EXPECT_EQ(list("admin-token").experiments_size(), 0);
}

TEST_F(AccessControlTest, OneCallerHoldsAtMostItsCapOfWatchStreams) {
  start(/*max_watches=*/1);
  const std::string id = submit_ok("alice-token");
  v1::WatchExperimentRequest request;
  request.set_id(id);
  grpc::ClientContext first_context;
  auto first = experiments("alice-token")->WatchExperiment(&first_context, request);
  v1::ExperimentEvent event;
  ASSERT_TRUE(first->Read(&event));  // the snapshot: the stream is open and held
  grpc::ClientContext second_context;
  auto second = experiments("alice-token")->WatchExperiment(with_deadline(second_context), request);
  EXPECT_FALSE(second->Read(&event));
  EXPECT_EQ(second->Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // Another caller has a cap of its own.
  grpc::ClientContext admin_context;
  auto admin = experiments("admin-token")->WatchExperiment(&admin_context, request);
  EXPECT_TRUE(admin->Read(&event));
  admin_context.TryCancel();
  first_context.TryCancel();
  admin->Finish();
  first->Finish();
}

TEST(PrincipalDirectory, RefusesFilesThatCouldNameTheWrongCaller) {
  const std::string token = sha256_hex("t");
  EXPECT_NO_THROW(PrincipalDirectory::parse("principals:\n  - {name: a, roles: [user], token_sha256: " + token + "}\n",
                                            "p.yaml"));
  const std::vector<std::string> bad = {
      "principals: {}\n",
      "principals:\n  - {name: a, roles: [root], certificate: a}\n",
      "principals:\n  - {name: a, roles: [], certificate: a}\n",
      "principals:\n  - {name: a, roles: [user]}\n",
      "principals:\n  - {name: a, roles: [user], token_sha256: abc}\n",
      "principals:\n  - {name: a, roles: [user], certificate: a, extra: 1}\n",
      "principals:\n  - {name: a, roles: [user], certificate: a}\n  - {name: a, roles: [user], certificate: b}\n",
      "principals:\n  - {name: a, roles: [user], certificate: c}\n  - {name: b, roles: [user], certificate: c}\n",
  };
  for (const auto& text : bad) EXPECT_THROW(PrincipalDirectory::parse(text, "p.yaml"), std::runtime_error) << text;
  const auto directory = PrincipalDirectory::parse(
      "principals:\n  - {name: a, roles: [user, worker], token_sha256: " + token + ", certificate: node-a}\n", "p");
  ASSERT_TRUE(directory.by_token("t"));
  EXPECT_TRUE(directory.by_token("t")->has(Role::kWorker));
  EXPECT_FALSE(directory.by_token("u"));
  EXPECT_EQ(directory.by_certificate({"other", "node-a"})->name, "a");
  EXPECT_FALSE(directory.by_certificate({"node-b"}));
}

TEST(OwnerMigration, ADatabaseFromBeforeOwnersOpensAndKeepsItsExperiments) {
  ScratchDir dir("owner_migration");
  auto options = loopback_options(dir).coordinator;
  std::string id;
  {
    Coordinator coordinator(options);
    v1::SubmitExperimentRequest request;
    request.set_config_yaml(kTinyConfig);
    id = coordinator.submit(request, "alice").experiment().id();
    coordinator.shutdown();
  }
  {
    // What toda wrote before owners: schema version 1, no owner column
    // (and none of the later tables).
    SqliteDb db(options.db_path);
    db.exec("ALTER TABLE experiments DROP COLUMN owner");
    db.exec("DROP TABLE stage_profiles");
    db.exec("DROP TABLE logs");
    db.exec("DROP TABLE log_drops");
    db.exec("DROP TABLE counters");
    db.exec("PRAGMA user_version = 1");
  }
  {
    CoordinatorStore store(options.db_path);
    EXPECT_EQ(store.schema_version(), CoordinatorStore::kSchemaVersion);
    EXPECT_TRUE(store.profiles(id).empty());  // v3's table exists now
    EXPECT_TRUE(store.logs_after(id, 0, v1::STAGE_UNSPECIFIED, -1, 10).empty());  // and v4's
    EXPECT_EQ(store.dropped_logs(id), 0);
    EXPECT_EQ(store.max_experiment_seq(), 1);
  }
  Coordinator coordinator(options);
  const auto e = coordinator.get(id);
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(e.owner(), "");  // unknown: only admins may act on it
  EXPECT_FALSE(may_access(Principal{"alice", {Role::kUser}}, e));
  EXPECT_TRUE(may_access(Principal{"root", {Role::kAdmin}}, e));
  v1::SubmitExperimentRequest request;
  request.set_config_yaml(kTinyConfig);
  EXPECT_EQ(coordinator.submit(request, "bob").experiment().owner(), "bob");
  coordinator.shutdown();
}

}  // namespace
}  // namespace toda::server
