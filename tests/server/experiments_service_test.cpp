// The Experiments service over real gRPC on loopback, on a real SQLite file.
#include "server/experiments_service.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "server/experiment_state.h"
#include "server/rendezvous.h"
#include "server_test_support.h"

namespace toda::server {
namespace {

using namespace testing_support;

class ExperimentsServiceTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }
  void start(const std::string& listen = "127.0.0.1:0", const std::string& config_root = "") {
    auto options = loopback_options(dir_);
    options.listen = listen;
    options.coordinator.paths.config_root = config_root;
    options.coordinator.paths.data_roots = data_roots_;
    options.coordinator.paths.artifact_root = options.coordinator.artifact_root;
    server_ = std::make_unique<CoordinatorServer>(options);
    stub_ = v1::Experiments::NewStub(rpc::make_channel(server_->target()));
  }
  void restart() {
    server_->shutdown();
    server_.reset();
    start();
  }

  v1::ListExperimentsResponse list(std::vector<v1::ExperimentState> states = {}, int page_size = 0,
                                   const std::string& token = "", grpc::Status* status_out = nullptr) {
    v1::ListExperimentsRequest request;
    for (const auto s : states) request.add_states(s);
    request.set_page_size(page_size);
    request.set_page_token(token);
    v1::ListExperimentsResponse response;
    grpc::ClientContext context;
    const auto status = stub_->ListExperiments(with_deadline(context), request, &response);
    if (status_out) {
      *status_out = status;
    } else {
      EXPECT_TRUE(status.ok()) << status.error_message();
    }
    return response;
  }

  grpc::Status cancel(const std::string& id, v1::Experiment* out = nullptr, const std::string& reason = "") {
    v1::CancelExperimentRequest request;
    request.set_id(id);
    request.set_reason(reason);
    v1::Experiment e;
    grpc::ClientContext context;
    const auto status = stub_->CancelExperiment(with_deadline(context), request, &e);
    if (out) *out = e;
    return status;
  }

  // Everything a client can observe, to compare before and after a bad call.
  std::string observable_state() {
    std::string all;
    const auto listed = list({}, 500);
    for (const auto& e : listed.experiments()) {
      all += get_experiment(*stub_, e.id()).SerializeAsString();
      v1::GetResultsRequest request;
      request.set_id(e.id());
      v1::GetResultsResponse results;
      grpc::ClientContext context;
      EXPECT_TRUE(stub_->GetResults(with_deadline(context), request, &results).ok());
      all += results.SerializeAsString();
    }
    return all;
  }

  std::vector<std::string> data_roots_;
  ScratchDir dir_{"experiments_service"};
  std::unique_ptr<CoordinatorServer> server_;
  std::unique_ptr<v1::Experiments::Stub> stub_;
};

TEST_F(ExperimentsServiceTest, SubmitGetAndList) {
  const auto r = submit(*stub_, kTinyConfig, {"seed=9", "service.trainers=3"});
  ASSERT_TRUE(r.created());
  const auto& e = r.experiment();
  EXPECT_EQ(e.id(), "exp-000001");
  EXPECT_EQ(e.name(), "tiny");
  EXPECT_EQ(e.state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(e.current_stage(), v1::STAGE_TARGETMIX);
  EXPECT_EQ(e.attempt_status(), v1::ATTEMPT_STATUS_PENDING);
  ASSERT_EQ(e.plan_size(), 4);
  EXPECT_EQ(e.plan(0).trainers(), 3);
  EXPECT_EQ(e.plan(0).augmenters(), 2);
  EXPECT_EQ(e.overrides_size(), 2);

  const auto got = get_experiment(*stub_, e.id());
  EXPECT_NE(got.config_yaml().find("seed: 9"), std::string::npos) << got.config_yaml();
  EXPECT_GT(got.created_unix_ms(), 0);

  for (int i = 0; i < 4; ++i) submit(*stub_, "seed: " + std::to_string(i) + "\nstages: [targetmix, evaluate]\n");
  const auto page1 = list({}, 2);
  ASSERT_EQ(page1.experiments_size(), 2);
  EXPECT_EQ(page1.experiments(0).id(), "exp-000005");
  EXPECT_EQ(page1.experiments(1).id(), "exp-000004");
  EXPECT_TRUE(page1.experiments(0).config_yaml().empty());  // lists leave the config out
  ASSERT_FALSE(page1.next_page_token().empty());
  const auto page2 = list({}, 2, page1.next_page_token());
  ASSERT_EQ(page2.experiments_size(), 2);
  EXPECT_EQ(page2.experiments(0).id(), "exp-000003");
  const auto page3 = list({}, 2, page2.next_page_token());
  ASSERT_EQ(page3.experiments_size(), 1);
  EXPECT_TRUE(page3.next_page_token().empty());
  EXPECT_EQ(page3.experiments(0).id(), "exp-000001");
  EXPECT_EQ(page3.experiments(0).name(), "tiny");
  EXPECT_EQ(page1.experiments(0).plan_size(), 2);  // runs only targetmix and evaluate
  EXPECT_EQ(page1.experiments(0).name(), "exp-000005");  // no name given: the id

  v1::Experiment cancelled;
  ASSERT_TRUE(cancel("exp-000002", &cancelled, "not needed").ok());
  EXPECT_EQ(cancelled.state(), v1::EXPERIMENT_STATE_CANCELLED);
  EXPECT_EQ(cancelled.error(), "cancelled: not needed");
  const auto only_cancelled = list({v1::EXPERIMENT_STATE_CANCELLED});
  ASSERT_EQ(only_cancelled.experiments_size(), 1);
  EXPECT_EQ(only_cancelled.experiments(0).id(), "exp-000002");
  EXPECT_EQ(list({v1::EXPERIMENT_STATE_QUEUED}).experiments_size(), 4);
}

TEST_F(ExperimentsServiceTest, IdempotencyKeyMakesRetriesSafe) {
  const auto first = submit(*stub_, kTinyConfig, {"seed=1"}, nullptr, "retry-me");
  ASSERT_TRUE(first.created());
  const auto again = submit(*stub_, kTinyConfig, {"seed=1"}, nullptr, "retry-me");
  EXPECT_FALSE(again.created());
  EXPECT_EQ(again.experiment().id(), first.experiment().id());
  grpc::Status status;
  submit(*stub_, kTinyConfig, {"seed=2"}, &status, "retry-me");
  EXPECT_EQ(status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_NE(status.error_message().find(first.experiment().id()), std::string::npos);
  EXPECT_EQ(list().experiments_size(), 1);
}

TEST_F(ExperimentsServiceTest, BadCallsGetClearCodesAndChangeNothing) {
  submit(*stub_, kTinyConfig);
  const auto finished = submit(*stub_, kTinyConfig).experiment().id();
  ASSERT_TRUE(cancel(finished).ok());
  const std::string before = observable_state();

  // Unknown experiment.
  {
    v1::GetExperimentRequest request;
    request.set_id("exp-999999");
    v1::Experiment e;
    grpc::ClientContext context;
    const auto status = stub_->GetExperiment(with_deadline(context), request, &e);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_NE(status.error_message().find("exp-999999"), std::string::npos);
  }
  EXPECT_EQ(cancel("exp-999999").error_code(), grpc::StatusCode::NOT_FOUND);
  {
    v1::GetResultsRequest request;
    request.set_id("nope");
    v1::GetResultsResponse r;
    grpc::ClientContext context;
    EXPECT_EQ(stub_->GetResults(with_deadline(context), request, &r).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {
    v1::WatchExperimentRequest request;
    request.set_id("nope");
    grpc::ClientContext context;
    auto reader = stub_->WatchExperiment(with_deadline(context), request);
    v1::ExperimentEvent ev;
    EXPECT_FALSE(reader->Read(&ev));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }
  // Malformed config and bad overrides: INVALID_ARGUMENT naming the key.
  grpc::Status status;
  submit(*stub_, "stages: [targetmix\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("'config'"), std::string::npos) << status.error_message();
  submit(*stub_, kTinyConfig, {"service.trainers=many"}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("service.trainers"), std::string::npos) << status.error_message();
  submit(*stub_, kTinyConfig, {"no-equals-sign"}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("no-equals-sign"), std::string::npos) << status.error_message();
  submit(*stub_, "stages: [advmix]\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("stages"), std::string::npos) << status.error_message();
  // Oversized: over the coordinator's config limit (64 KiB here), and over
  // gRPC's message limit (1 MiB here).
  submit(*stub_, "seed: 1\npad: \"" + std::string(100 << 10, 'x') + "\"\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  submit(*stub_, "seed: 1\npad: \"" + std::string(2 << 20, 'x') + "\"\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  // Bad list arguments.
  list({}, 0, "garbage", &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  list({v1::EXPERIMENT_STATE_UNSPECIFIED}, 0, "", &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  list({}, -1, "", &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // Cancelling a finished experiment.
  const auto again = cancel(finished);
  EXPECT_EQ(again.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(again.error_message().find("CANCELLED"), std::string::npos) << again.error_message();

  EXPECT_EQ(observable_state(), before);
  EXPECT_EQ(list().experiments_size(), 2);
}

TEST_F(ExperimentsServiceTest, WatchStartsWithASnapshotAndEndsWhenFinal) {
  const auto id = submit(*stub_, kTinyConfig).experiment().id();
  std::vector<v1::ExperimentEvent> events;
  grpc::Status watch_status;
  std::thread watcher([&] {
    v1::WatchExperimentRequest request;
    request.set_id(id);
    grpc::ClientContext context;
    with_deadline(context, 10000);
    auto reader = stub_->WatchExperiment(&context, request);
    v1::ExperimentEvent ev;
    while (reader->Read(&ev)) events.push_back(ev);
    watch_status = reader->Finish();
  });
  // Let the watch begin, then cancel.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(cancel(id, nullptr, "stop").ok());
  watcher.join();
  EXPECT_TRUE(watch_status.ok()) << watch_status.error_message();
  ASSERT_GE(events.size(), 2u);
  ASSERT_TRUE(events.front().has_snapshot());
  EXPECT_EQ(events.front().snapshot().state(), v1::EXPERIMENT_STATE_QUEUED);
  ASSERT_TRUE(events.back().has_state_change());
  EXPECT_EQ(events.back().state_change().from_state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(events.back().state_change().to_state(), v1::EXPERIMENT_STATE_CANCELLED);
  EXPECT_EQ(events.back().state_change().reason(), "cancelled: stop");
  for (std::size_t i = 1; i < events.size(); ++i) EXPECT_GT(events[i].sequence(), events[i - 1].sequence());

  // A final experiment: the snapshot, then the stream ends.
  v1::WatchExperimentRequest request;
  request.set_id(id);
  grpc::ClientContext context;
  auto reader = stub_->WatchExperiment(with_deadline(context), request);
  v1::ExperimentEvent ev;
  ASSERT_TRUE(reader->Read(&ev));
  EXPECT_EQ(ev.snapshot().state(), v1::EXPERIMENT_STATE_CANCELLED);
  EXPECT_FALSE(reader->Read(&ev));
  EXPECT_TRUE(reader->Finish().ok());
}

TEST_F(ExperimentsServiceTest, ExperimentsSurviveARestart) {
  const auto a = submit(*stub_, kTinyConfig).experiment();
  const auto b = submit(*stub_, "seed: 2\n", {}, nullptr, "key-b").experiment();
  ASSERT_TRUE(cancel(a.id()).ok());
  restart();
  const auto listed = list();
  ASSERT_EQ(listed.experiments_size(), 2);
  EXPECT_EQ(get_experiment(*stub_, a.id()).state(), v1::EXPERIMENT_STATE_CANCELLED);
  const auto b2 = get_experiment(*stub_, b.id());
  EXPECT_EQ(b2.state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(b2.config_yaml(), b.config_yaml());
  // The idempotency key and the id sequence carry over.
  EXPECT_FALSE(submit(*stub_, "seed: 2\n", {}, nullptr, "key-b").created());
  EXPECT_EQ(submit(*stub_, "seed: 3\n").experiment().id(), "exp-000003");
}

// A workers' config folder with what a TODA experiment reads: a base
// config, the model, the stage-1 pipeline and the datasets (only their
// existence matters to the submission check).
std::string write_config_root(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string root = dir + "/configs";
  for (const char* sub : {"models", "augment", "data/source", "data/target/splits"}) fs::create_directories(root + "/" + sub);
  std::ofstream(root + "/models/tiny.yaml") << "name: tiny\n";
  std::ofstream(root + "/augment/s1.yaml") << "ops: []\n";
  std::ofstream(root + "/data/target/splits/train.txt") << "scene-0001\n";
  std::ofstream(root + "/data/target/splits/val.txt") << "scene-0002\n";
  std::ofstream(root + "/_base.yaml") << "model: models/tiny.yaml\n"
                                         "labels: {fraction: 0.1}\n"
                                         "stage1: {variant: mix, pipeline: augment/s1.yaml, epochs: 1}\n"
                                         "output_dir: runs/exp\n";
  return root;
}

constexpr const char* kGoodExperiment =
    "name: good\n"                                                                          // 1
    "base: _base.yaml\n"                                                                    // 2
    "stages: [targetmix, evaluate]\n"                                                       // 3
    "service: {trainers: 1, augmenters: 1}\n"                                               // 4
    "data:\n"                                                                               // 5
    "  source: {format: waymo, root: data/source, split: train}\n"                          // 6
    "  target_train: {format: nuscenes, root: data/target, split: splits/train.txt}\n"      // 7
    "  target_val: {format: nuscenes, root: data/target, split: splits/val.txt}\n"          // 8
    "stage1:\n"                                                                             // 9
    "  epochs: 2\n";                                                                        // 10

v1::SubmitExperimentRequest submission(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  v1::SubmitExperimentRequest request;
  request.set_config_yaml(yaml);
  request.set_config_path("configs/experiments/mine.yaml");
  for (const auto& o : overrides) request.add_overrides(o);
  return request;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// The coordinator runs the workers' own validation of the whole config
// before anything is queued: an unknown key, a value out of range or of the
// wrong type, a dataset that is not there are refused with INVALID_ARGUMENT
// naming the file, the line and the key. (The coordinator read only
// `stages:` and `service:` before and queued all of these.)
TEST_F(ExperimentsServiceTest, SubmitRefusesWhatTheWorkersWouldRefuseNamingFileLineAndKey) {
  const std::string config_root = write_config_root(dir_.path);
  server_->shutdown();
  server_.reset();
  start("127.0.0.1:0", config_root);

  auto refused = [&](const v1::SubmitExperimentRequest& request) {
    v1::SubmitExperimentResponse response;
    grpc::ClientContext context;
    const auto status = stub_->SubmitExperiment(with_deadline(context), request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    return status.error_message();
  };
  // A top-level typo (line 11).
  std::string m = refused(submission(std::string(kGoodExperiment) + "checkpoint_every_step: 5\n"));
  EXPECT_NE(m.find("configs/experiments/mine.yaml:11"), std::string::npos) << m;
  EXPECT_NE(m.find("checkpoint_every_step"), std::string::npos) << m;
  // A typo in a nested map.
  m = refused(submission(replaced(kGoodExperiment, "  epochs: 2\n", "  epochs: 2\n  bach_size: 4\n")));
  EXPECT_NE(m.find("stage1.bach_size"), std::string::npos) << m;
  // stage1.epochs out of range, and not a number, in the file (line 10).
  m = refused(submission(replaced(kGoodExperiment, "epochs: 2", "epochs: -1")));
  EXPECT_NE(m.find("configs/experiments/mine.yaml:10: 'stage1.epochs'"), std::string::npos) << m;
  m = refused(submission(replaced(kGoodExperiment, "epochs: 2", "epochs: abc")));
  EXPECT_NE(m.find("configs/experiments/mine.yaml:10: 'stage1.epochs'"), std::string::npos) << m;
  EXPECT_NE(m.find("abc"), std::string::npos) << m;
  // ... and by an override, which the message names.
  m = refused(submission(kGoodExperiment, {"stage1.epochs=-1"}));
  EXPECT_NE(m.find("'stage1.epochs'"), std::string::npos) << m;
  EXPECT_NE(m.find("override 'stage1.epochs=-1'"), std::string::npos) << m;
  // A dataset that is not on the shared roots (line 7).
  m = refused(submission(replaced(kGoodExperiment, "root: data/target, split: splits/train.txt",
                                  "root: data/missing, split: splits/train.txt")));
  EXPECT_NE(m.find("configs/experiments/mine.yaml:7: 'data.target_train.root'"), std::string::npos) << m;
  EXPECT_NE(m.find(std::filesystem::path(config_root + "/data/missing").lexically_normal().string()), std::string::npos)
      << m;
  m = refused(submission(replaced(kGoodExperiment, "splits/val.txt", "splits/vall.txt")));
  EXPECT_NE(m.find("'data.target_val.split'"), std::string::npos) << m;
  // A required key the base does not supply either, and a rule between keys.
  m = refused(submission(kGoodExperiment, {"data.source=null"}));
  EXPECT_NE(m.find("'stage1.variant'"), std::string::npos) << m;
  m = refused(submission(replaced(kGoodExperiment, "base: _base.yaml\n", "")));
  EXPECT_NE(m.find("'model'"), std::string::npos) << m;
  // A missing base.
  m = refused(submission(replaced(kGoodExperiment, "_base.yaml", "_nope.yaml")));
  EXPECT_NE(m.find("_nope.yaml"), std::string::npos) << m;
  EXPECT_EQ(list().experiments_size(), 0);  // nothing was queued

  // The good config (merged with its base) is queued.
  v1::SubmitExperimentResponse response;
  grpc::ClientContext context;
  const auto status = stub_->SubmitExperiment(with_deadline(context), submission(kGoodExperiment), &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.experiment().state(), v1::EXPERIMENT_STATE_QUEUED);
  EXPECT_EQ(list().experiments_size(), 1);
}

// Without the workers' config root the coordinator cannot read bases: it
// still refuses unknown keys and bad values of the keys present.
TEST_F(ExperimentsServiceTest, WithoutAConfigRootTheKeysPresentAreStillChecked) {
  grpc::Status status;
  submit(*stub_, std::string(kTinyConfig) + "stage_1: {epochs: 3}\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("the submitted config:4: 'stage_1'"), std::string::npos)
      << status.error_message();
  submit(*stub_, "base: _stage2.yaml\nstage1: {epochs: abc}\n", {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find(":2: 'stage1.epochs'"), std::string::npos) << status.error_message();
  submit(*stub_, kTinyConfig, {"labels.fraction=2"}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("'labels.fraction'"), std::string::npos) << status.error_message();
  EXPECT_EQ(list().experiments_size(), 0);
  // A partial config whose base the workers hold is accepted.
  EXPECT_TRUE(submit(*stub_, "base: _stage2.yaml\nstage1: {epochs: 3}\nservice: {trainers: 2}\n").created());
}

// A coordinator that confines paths to shared data roots sees them: without
// a config root it still refuses an absolute dataset path that is not there.
TEST_F(ExperimentsServiceTest, ADatasetMissingFromTheSharedRootsIsRefused) {
  const std::string data = std::filesystem::path(dir_.path + "/data").lexically_normal().string();
  std::filesystem::create_directories(data + "/waymo");
  data_roots_ = {data};
  server_->shutdown();
  server_.reset();
  start();
  grpc::Status status;
  submit(*stub_, std::string(kTinyConfig) + "data:\n  source: {format: waymo, root: " + data + "/wayom, split: train}\n",
         {}, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find(":5: 'data.source.root': does not exist: " + data + "/wayom"),
            std::string::npos)
      << status.error_message();
  EXPECT_EQ(list().experiments_size(), 0);
  EXPECT_TRUE(submit(*stub_, std::string(kTinyConfig) + "data:\n  source: {format: waymo, root: " + data +
                                 "/waymo, split: train}\n")
                  .created());
}

}  // namespace
}  // namespace toda::server
