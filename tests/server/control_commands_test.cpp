// The control CLI (`toda submit | list | status | watch | cancel | resume | results |
// workers`) run in-process against a coordinator on loopback.
#include "client/control_commands.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "client/certs_command.h"
#include "client/unknown_command.h"
#include "server/rendezvous.h"
#include "server_test_support.h"

namespace toda::client {
namespace {

using namespace server::testing_support;

struct CliRun {
  int code = -1;
  std::string out;
  std::string err;
};

// Runs `toda <args...>` through the same CLI::App set-up as toda_main.
CliRun toda(std::vector<std::string> args) {
  CLI::App app{"toda"};
  app.require_subcommand(1);
  int exit_code = 0;
  add_control_commands(app, exit_code);
  add_certs_commands(app, exit_code);
  std::vector<std::string> argv_storage = {"toda"};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_storage) argv.push_back(a.data());
  std::ostringstream out, err;
  auto* old_out = std::cout.rdbuf(out.rdbuf());
  auto* old_err = std::cerr.rdbuf(err.rdbuf());
  CliRun run;
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
    run.code = exit_code;
  } catch (const CLI::ParseError& e) {
    run.code = app.exit(e);
  }
  std::cout.rdbuf(old_out);
  std::cerr.rdbuf(old_err);
  run.out = out.str();
  run.err = err.str();
  return run;
}

class ControlCommandsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<server::CoordinatorServer>(loopback_options(dir_, 150));
    address_ = server_->target();
    config_ = dir_.path + "/experiment.yaml";
    std::ofstream(config_) << "name: cli-test\nseed: 5\nstages: [evaluate]\nservice: {trainers: 1, augmenters: 0}\n";
  }
  CliRun ctl(std::vector<std::string> args) {
    args.push_back("--coordinator");
    args.push_back(address_);
    return toda(args);
  }

  ScratchDir dir_{"control_commands"};
  std::unique_ptr<server::CoordinatorServer> server_;
  std::string address_;
  std::string config_;
};

TEST(UnknownCommand, NamesTheWordAndTheClosestCommand) {
  EXPECT_EQ(edit_distance("", ""), 0u);
  EXPECT_EQ(edit_distance("logs", "logz"), 1u);
  EXPECT_EQ(edit_distance("sybmit", "submit"), 1u);
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);
  EXPECT_EQ(edit_distance("abc", ""), 3u);
  const std::vector<std::string> names{"submit", "status", "list", "logs", "watch"};
  EXPECT_EQ(closest_command("sybmit", names), "submit");
  EXPECT_EQ(closest_command("lsit", names), std::nullopt);  // a swap is 2 edits, over the limit of 1 for 4 letters
  EXPECT_EQ(closest_command("stauts", names), "status");
  EXPECT_EQ(closest_command("zzzzzz", names), std::nullopt);

  CLI::App app{"t"};
  app.add_subcommand("submit", "s");
  app.add_subcommand("status", "s");
  app.add_subcommand("trainer", "internal")->group("");
  auto check = [&](std::vector<const char*> args) {
    args.insert(args.begin(), "toda");
    return check_command_name(app, static_cast<int>(args.size()), args.data());
  };
  EXPECT_EQ(check({}), std::nullopt);
  EXPECT_EQ(check({"--help"}), std::nullopt);
  EXPECT_EQ(check({"status", "exp-1"}), std::nullopt);
  EXPECT_EQ(check({"trainer"}), std::nullopt);  // internal, but a command
  const auto typo = check({"sybmit", "x.yaml"});
  ASSERT_TRUE(typo);
  EXPECT_NE(typo->find("unknown command 'sybmit'"), std::string::npos) << *typo;
  EXPECT_NE(typo->find("Did you mean 'submit'?"), std::string::npos) << *typo;
  const auto internal = check({"trainr"});  // internal commands are never suggested
  ASSERT_TRUE(internal);
  EXPECT_EQ(internal->find("Did you mean"), std::string::npos) << *internal;
}

TEST(ControlCommandsUnreachable, ExitCodeTwoWithOneLineFast) {
  const int port = server::pick_free_port();  // nothing listens there
  const auto start = std::chrono::steady_clock::now();
  const auto run = toda({"status", "exp-000001", "--coordinator", "127.0.0.1:" + std::to_string(port)});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(run.code, 2);
  EXPECT_TRUE(run.out.empty());
  EXPECT_NE(run.err.find("cannot reach the coordinator at 127.0.0.1:" + std::to_string(port)), std::string::npos)
      << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  EXPECT_LT(seconds, 3.0);
  // The address also comes from TODA_COORDINATOR.
  ::setenv("TODA_COORDINATOR", ("127.0.0.1:" + std::to_string(port)).c_str(), 1);
  const auto from_env = toda({"list", "--connect-timeout", "0.5"});
  ::unsetenv("TODA_COORDINATOR");
  EXPECT_EQ(from_env.code, 2);
  EXPECT_NE(from_env.err.find(std::to_string(port)), std::string::npos) << from_env.err;
}

TEST_F(ControlCommandsTest, SubmitListStatusCancel) {
  auto run = ctl({"submit", config_, "--set", "seed=6"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out, "exp-000001  cli-test  QUEUED\n");

  run = ctl({"submit", config_, "--json", "--name", "second"});
  ASSERT_EQ(run.code, 0) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  EXPECT_EQ(json["experiment"]["id"], "exp-000002");
  EXPECT_EQ(json["experiment"]["name"], "second");
  EXPECT_EQ(json["experiment"]["state"], "EXPERIMENT_STATE_QUEUED");
  EXPECT_EQ(json["created"], true);

  run = ctl({"list"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out.find("ID"), 0u) << run.out;
  EXPECT_LT(run.out.find("exp-000002"), run.out.find("exp-000001")) << run.out;  // newest first
  EXPECT_NE(run.out.find("OWNER"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("local"), std::string::npos) << run.out;  // a coordinator without principals
  run = ctl({"list", "--json", "--limit", "1"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["experiments"].size(), 1u);
  run = ctl({"list", "--state", "bogus"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("bogus"), std::string::npos);

  run = ctl({"status", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("QUEUED"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("evaluate(1T/0A)"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("seed=6"), std::string::npos) << run.out;
  run = ctl({"status", "exp-000404"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("NOT_FOUND"), std::string::npos) << run.err;

  // Absolute times: today's UTC date, ISO 8601.
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char today[16];
  std::strftime(today, sizeof(today), "%Y-%m-%dT", &tm);
  run = ctl({"status", "exp-000001", "--utc"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find(std::string("created    ") + today), std::string::npos) << run.out;
  EXPECT_EQ(run.out.find(" ago"), std::string::npos) << run.out;
  run = ctl({"list", "--utc"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find(today), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("Z\n"), std::string::npos) << run.out;

  run = ctl({"cancel", "exp-000001", "--reason", "typo"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out, "exp-000001  CANCELLED\n");
  run = ctl({"status", "exp-000001"});
  EXPECT_NE(run.out.find("attempts   evaluate g0 cancelled: typo\n"), std::string::npos) << run.out;
  // describe: the status, the attempt's times, and the effective config
  // with the override in it.
  run = ctl({"describe", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("exp-000001  cli-test"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("evaluate g0"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("cancelled"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find(std::string("created    ") + today), std::string::npos) << run.out;
  const std::size_t config_at = run.out.find("config (as the workers receive it");
  ASSERT_NE(config_at, std::string::npos) << run.out;
  EXPECT_NE(run.out.find("seed: 6", config_at), std::string::npos) << run.out;
  run = ctl({"describe", "exp-000404"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("NOT_FOUND"), std::string::npos) << run.err;
  run = ctl({"cancel", "exp-000001"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("FAILED_PRECONDITION"), std::string::npos) << run.err;
  run = ctl({"watch", "exp-000001"});
  EXPECT_EQ(run.code, 1);  // it ended CANCELLED
  EXPECT_NE(run.out.find("CANCELLED"), std::string::npos) << run.out;

  run = ctl({"submit", dir_.path + "/missing.yaml"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("missing.yaml"), std::string::npos);
  std::ofstream(dir_.path + "/bad.yaml") << "stages: [targetmix\n";
  run = ctl({"submit", dir_.path + "/bad.yaml"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("INVALID_ARGUMENT"), std::string::npos) << run.err;
}

TEST_F(ControlCommandsTest, WatchFollowsAStageAndResultsPrintTheTable) {
  auto run = ctl({"submit", config_});
  ASSERT_EQ(run.code, 0) << run.err;
  FakeWorker trainer(address_, v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());
  trainer.start_heartbeats();

  std::thread work([&] {
    const auto a = trainer.take_assignment();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let the watch begin
    v1::ReportProgressResponse progress;
    EXPECT_TRUE(trainer.report(a.assignment_id(), 5, 10, 0.25, &progress).ok());
    v1::ResultRow row;
    row.set_run("toda");
    row.set_split("target/val");
    row.set_object_class("car");
    row.set_ap(0.756);
    row.set_nds(0.685);
    row.set_closed_gap(0.9);
    v1::CompleteAssignmentResponse done;
    EXPECT_TRUE(trainer.complete(a.assignment_id(), true, &done, {}, {row}).ok());
  });
  run = ctl({"watch", "exp-000001"});
  work.join();
  EXPECT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("evaluate g0  step 5/10 50%  loss 0.2500  64.0 samples/s"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("-> SUCCEEDED"), std::string::npos) << run.out;

  run = ctl({"results", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("RUN"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("toda"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("75.6"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("68.5"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("90.0%"), std::string::npos) << run.out;
  run = ctl({"results", "exp-000001", "--json"});
  ASSERT_EQ(run.code, 0) << run.err;
  const double ap = nlohmann::json::parse(run.out)["rows"][0]["ap"];
  EXPECT_DOUBLE_EQ(ap, 0.756);

  run = ctl({"workers"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find(trainer.id()), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("idle"), std::string::npos) << run.out;
  run = ctl({"workers", "--json"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["workers"][0]["role"], "WORKER_ROLE_TRAINER");
  // A finished experiment: watch prints the snapshot and exits 0.
  run = ctl({"watch", "exp-000001", "--json"});
  EXPECT_EQ(run.code, 0);
  EXPECT_EQ(nlohmann::json::parse(run.out.substr(0, run.out.find('\n')))["snapshot"]["state"],
            "EXPERIMENT_STATE_SUCCEEDED");
}

// `toda status` and `toda watch` show every attempt's failure and why a
// queued experiment waits; `toda resume` continues a FAILED one; `toda
// submit` names the file, line and key of a config the workers would refuse.
TEST_F(ControlCommandsTest, ResumeStatusAndWatchShowEveryAttemptAndWhyItWaits) {
  std::ofstream(dir_.path + "/typo.yaml") << "name: typo\nstage_1: {epochs: 2}\n";
  auto run = ctl({"submit", dir_.path + "/typo.yaml"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find(dir_.path + "/typo.yaml:2: 'stage_1': unknown key"), std::string::npos) << run.err;

  run = ctl({"submit", config_, "--set", "service.max_attempts=1"});
  ASSERT_EQ(run.code, 0) << run.err;
  run = ctl({"status", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("waiting    waiting for 1 trainer, 0 idle of 0 registered"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("attempts   evaluate g0 pending"), std::string::npos) << run.out;

  FakeWorker trainer(address_, v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());
  trainer.start_heartbeats();
  auto a = trainer.take_assignment();
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(trainer.complete(a.assignment_id(), false, &done, {}, {}, true, "the disk is on fire").ok());
  run = ctl({"status", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("FAILED"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("attempts   evaluate g0 failed: worker " + trainer.id() +
                         " (trainer rank 0) failed: the disk is on fire"),
            std::string::npos)
      << run.out;
  run = ctl({"watch", "exp-000001"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.out.find("   evaluate g0 failed: worker"), std::string::npos) << run.out;

  run = ctl({"resume", "exp-000001", "--reason", "new disk"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out.find("exp-000001  EVALUATE  (stage evaluate, attempt g1"), 0u) << run.out;
  a = trainer.take_assignment();
  EXPECT_EQ(a.generation(), 1);
  ASSERT_TRUE(trainer.complete(a.assignment_id(), true, &done).ok());
  run = ctl({"status", "exp-000001"});
  EXPECT_NE(run.out.find("SUCCEEDED"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("the disk is on fire\n             evaluate g1 succeeded"), std::string::npos) << run.out;
  run = ctl({"resume", "exp-000001"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("FAILED_PRECONDITION"), std::string::npos) << run.err;
}

TEST_F(ControlCommandsTest, ResultsProfilePrintsWhereEachStageSpentItsTime) {
  ASSERT_EQ(ctl({"submit", config_}).code, 0);
  FakeWorker trainer(address_, v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());
  trainer.start_heartbeats();
  const auto a = trainer.take_assignment();
  v1::StageProfile profile;
  profile.set_wall_seconds(20);
  (*profile.mutable_phase_seconds())["other"] = 1;
  (*profile.mutable_phase_seconds())["forward"] = 12;
  (*profile.mutable_phase_seconds())["data_wait"] = 0.8;
  profile.set_samples(160);
  profile.set_samples_per_second(8);
  profile.set_gpu_memory_peak_bytes(std::int64_t{3} << 30);
  profile.set_device_timed(true);
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(trainer.complete(a.assignment_id(), true, &done, {}, {}, true, "", &profile).ok());

  auto run = ctl({"results", "exp-000001", "--profile"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("evaluate g0 r0"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("0.80 s  4.0%"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("12.00 s  60.0%"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("3.00 GiB"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("device events"), std::string::npos) << run.out;
  // Phases in the pipeline's order, whatever order the map gives.
  EXPECT_LT(run.out.find("data_wait"), run.out.find("forward")) << run.out;
  EXPECT_LT(run.out.find("forward"), run.out.find("other")) << run.out;
  run = ctl({"results", "exp-000001", "--json"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(run.out)["profiles"][0]["phase_seconds"]["forward"].get<double>(), 12.0);

  // A `toda run` output folder: no coordinator needed.
  const std::string out_dir = dir_.path + "/run";
  std::filesystem::create_directories(out_dir);
  std::ofstream(out_dir + "/results.json") << R"({"name": "r", "profiles": [
      {"stage": "targetmix", "rank": 0, "wall_seconds": 10, "device_timed": false,
       "phase_seconds": {"other": 0.5, "backward": 3, "data_wait": 1.5}, "steps": 5, "samples": 40,
       "samples_per_second": 4, "gpu_memory_peak_bytes": 0},
      {"stage": "pseudo_label", "wall_seconds": 4, "phase_seconds": {"predict": 1, "adversarial_gradient": 3},
       "steps": 100, "samples": 100, "samples_per_second": 25}]})";
  run = toda({"results", "--profile", out_dir});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("targetmix g0 r0"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("pseudo_label g0 r0"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("1.50 s  15.0%"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("3.00 s  75.0%"), std::string::npos) << run.out;  // the gradients' share
  EXPECT_NE(run.out.find("host clock"), std::string::npos) << run.out;
  EXPECT_LT(run.out.find("data_wait"), run.out.find("backward")) << run.out;
  EXPECT_LT(run.out.find("predict"), run.out.find("adversarial_gradient")) << run.out;
  // A malformed profile is named, and nothing is printed as if it were fine.
  std::ofstream(out_dir + "/results.json") << R"({"profiles": [{"stage": "nonsense", "wall_seconds": 1,
      "phase_seconds": {}}]})";
  run = toda({"results", "--profile", out_dir + "/results.json"});
  EXPECT_NE(run.code, 0);
  EXPECT_NE(run.err.find("nonsense"), std::string::npos) << run.err;
}

// Sends log lines as a worker's LogShipper would, over the real Workers RPC.
grpc::Status send_logs(FakeWorker& worker, const std::string& assignment_id, const std::vector<std::string>& texts,
                       const std::string& level = "info", std::int64_t dropped = 0) {
  v1::SendLogsRequest request;
  request.set_worker_id(worker.id());
  request.set_generation(worker.generation());
  request.set_assignment_id(assignment_id);
  request.set_dropped_lines(dropped);
  for (const auto& t : texts) {
    auto* line = request.add_lines();
    line->set_time_unix_ms(1'766'000'000'000);
    line->set_level(level);
    line->set_text(t);
  }
  v1::SendLogsResponse response;
  grpc::ClientContext context;
  return worker.stub().SendLogs(with_deadline(context), request, &response);
}

// toda logs (filters, tail, follow), artifacts (list, checked download,
// paths that lead out refused), delete (refused while live), retry (from
// the start, nothing of the earlier run read), resubmit (with --set; a bad
// one queues nothing), list --watch.
TEST_F(ControlCommandsTest, LogsArtifactsDeleteRetryResubmitAndListWatch) {
  ASSERT_EQ(ctl({"submit", config_, "--set", "service.max_attempts=1"}).code, 0);
  FakeWorker trainer(address_, v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());
  trainer.start_heartbeats();
  const auto a = trainer.take_assignment();
  ASSERT_TRUE(send_logs(trainer, a.assignment_id(), {"loading the val split", "evaluating 40 frames"}).ok());
  ASSERT_TRUE(send_logs(trainer, a.assignment_id(), {"the disk is slow"}, "warning").ok());
  // Malformed batches are refused whole and change nothing.
  auto bad = send_logs(trainer, a.assignment_id(), {"x"}, "loud");
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.error_message().find("'loud'"), std::string::npos) << bad.error_message();
  EXPECT_EQ(send_logs(trainer, a.assignment_id(), std::vector<std::string>(1001, "y")).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(send_logs(trainer, "exp-000001/evaluate/g0/trainer7", {"z"}).error_code(), grpc::StatusCode::NOT_FOUND);
  // A line longer than the limit is cut, marked, and still valid UTF-8.
  ASSERT_TRUE(send_logs(trainer, a.assignment_id(), {std::string(9000, 'a') + "\xc3\xa9"}).ok());

  auto run = ctl({"logs", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("evaluate g0 trainer r0  info  loading the val split\n"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("warning  the disk is slow\n"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find(" [cut]\n"), std::string::npos);
  EXPECT_EQ(run.out.find("loud"), std::string::npos);
  EXPECT_EQ(std::count(run.out.begin(), run.out.end(), '\n'), 4) << run.out;
  EXPECT_LT(run.out.find("loading"), run.out.find("evaluating"));
  run = ctl({"logs", "exp-000001", "--tail", "2", "--stage", "evaluate", "--rank", "0"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out.find("evaluating"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("the disk is slow"), std::string::npos) << run.out;
  EXPECT_TRUE(ctl({"logs", "exp-000001", "--rank", "1"}).out.empty());
  EXPECT_TRUE(ctl({"logs", "exp-000001", "--stage", "targetmix"}).out.empty());
  run = ctl({"logs", "exp-000001", "--stage", "stage9"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("'stage9' is not a stage"), std::string::npos) << run.err;
  run = ctl({"logs", "exp-000404"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("NOT_FOUND"), std::string::npos) << run.err;
  run = ctl({"logs", "exp-000001", "--json", "--tail", "1"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["worker_id"], trainer.id());

  // A live experiment cannot be deleted.
  run = ctl({"delete", "exp-000001"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("FAILED_PRECONDITION"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("cancel it first"), std::string::npos) << run.err;

  // The stage writes a results file and fails; `logs --follow` sees the
  // last line and ends once the experiment is final.
  const std::string metrics_file = a.output_dir() + "/metrics.json";
  std::string payload;
  for (int i = 0; i < 70000; ++i) payload += std::to_string(i % 10);  // several chunks
  std::ofstream(metrics_file) << payload;
  CliRun followed;
  std::thread follow([&] { followed = ctl({"logs", "exp-000001", "-f", "--tail", "1"}); });
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  ASSERT_TRUE(send_logs(trainer, a.assignment_id(), {"giving up"}, "error").ok());
  v1::Artifact results;
  results.set_kind(v1::ARTIFACT_KIND_RESULTS);
  results.set_uri(metrics_file);
  v1::CompleteAssignmentResponse done;
  ASSERT_TRUE(trainer.complete(a.assignment_id(), false, &done, {results}, {}, true, "out of patience").ok());
  follow.join();
  EXPECT_EQ(followed.code, 0) << followed.err;
  EXPECT_NE(followed.out.find("error  giving up\n"), std::string::npos) << followed.out;

  run = ctl({"artifacts", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("evaluate/g0/metrics.json  results  evaluate g0"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("68.4 KiB"), std::string::npos) << run.out;
  run = ctl({"artifacts", "exp-000001", "--json"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["files"][0]["size_bytes"], "70000");  // int64 as a JSON string
  const std::string downloads = dir_.path + "/downloads";
  run = ctl({"artifacts", "exp-000001", "--download", downloads});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("sha256 ok"), std::string::npos) << run.out;
  std::ifstream got(downloads + "/evaluate/g0/metrics.json");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(got), {}), payload);
  EXPECT_FALSE(std::filesystem::exists(downloads + "/evaluate/g0/metrics.json.part"));
  run = ctl({"artifacts", "exp-000001", "--download", downloads, "--path", "nope.pt"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("'nope.pt' is not one of exp-000001's artifacts"), std::string::npos) << run.err;
  // Paths that lead outside the experiment's folder are refused by the coordinator.
  std::filesystem::create_symlink(dir_.path + "/coordinator.db", a.output_dir() + "/escape");
  auto experiments = v1::Experiments::NewStub(rpc::make_channel(address_));
  auto download = [&](const std::string& path) {
    v1::DownloadArtifactRequest request;
    request.set_id("exp-000001");
    request.set_path(path);
    grpc::ClientContext context;
    auto reader = experiments->DownloadArtifact(with_deadline(context), request);
    v1::ArtifactChunk chunk;
    std::string bytes;
    while (reader->Read(&chunk)) bytes += chunk.data();
    const auto status = reader->Finish();
    EXPECT_TRUE(status.ok() || bytes.empty()) << path;
    return status;
  };
  for (const std::string path : {"../coordinator.db", "/etc/passwd", "evaluate/g0/escape", "", "evaluate/./g0/metrics.json"}) {
    EXPECT_EQ(download(path).error_code(), grpc::StatusCode::INVALID_ARGUMENT) << path;
  }
  EXPECT_EQ(download("evaluate/g0/missing.pt").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(download("evaluate/g0/metrics.json").ok());
  std::filesystem::remove(a.output_dir() + "/escape");

  // retry: the first stage again at a new generation, reading nothing of
  // the failed run.
  run = ctl({"retry", "exp-000001", "--reason", "new disk"});
  ASSERT_EQ(run.code, 0) << run.err;
  // (The idle trainer may have it already: QUEUED, or EVALUATE and running.)
  EXPECT_EQ(run.out.find("exp-000001  "), 0u) << run.out;
  EXPECT_NE(run.out.find("(stage evaluate, attempt g1 "), std::string::npos) << run.out;
  EXPECT_NE(run.out.find(", from the start)\n"), std::string::npos) << run.out;
  const auto again = trainer.take_assignment();
  EXPECT_EQ(again.generation(), 1);
  EXPECT_EQ(again.inputs_size(), 0);
  EXPECT_EQ(again.start_step(), 0);
  ASSERT_TRUE(trainer.complete(again.assignment_id(), true, &done).ok());
  // The trainer leaves, so that what is submitted next stays queued.
  trainer.stop_heartbeats();
  {
    v1::DeregisterWorkerRequest request;
    request.set_worker_id(trainer.id());
    request.set_generation(trainer.generation());
    v1::DeregisterWorkerResponse response;
    grpc::ClientContext context;
    ASSERT_TRUE(trainer.stub().DeregisterWorker(with_deadline(context), request, &response).ok());
  }
  run = ctl({"status", "exp-000001"});
  EXPECT_NE(run.out.find("SUCCEEDED"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("evaluate g0 failed"), std::string::npos) << run.out;
  run = ctl({"retry", "exp-000001"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("only FAILED or CANCELLED experiments can be retried"), std::string::npos) << run.err;

  // resubmit: a new experiment from the submitted config, the earlier
  // overrides and then the new ones; a bad --set queues nothing.
  run = ctl({"resubmit", "exp-000001", "--set", "seed=9"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out, "exp-000002  cli-test  QUEUED  (resubmitted from exp-000001)\n");
  run = ctl({"status", "exp-000002", "--json"});
  const auto copy = nlohmann::json::parse(run.out);
  EXPECT_EQ(copy["resubmitted_from"], "exp-000001");
  EXPECT_EQ(copy["overrides"], nlohmann::json({"service.max_attempts=1", "seed=9"}));
  EXPECT_NE(copy["config_yaml"].get<std::string>().find("seed: 9"), std::string::npos);
  run = ctl({"resubmit", "exp-000001", "--set", "stage1.epochs=-1"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("stage1.epochs"), std::string::npos) << run.err;
  run = ctl({"resubmit", "exp-000001", "--set", "novalue"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("INVALID_ARGUMENT"), std::string::npos) << run.err;
  run = ctl({"resubmit", "exp-000404"});
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("NOT_FOUND"), std::string::npos) << run.err;
  run = ctl({"list", "--json"});
  EXPECT_EQ(nlohmann::json::parse(run.out)["experiments"].size(), 2u);

  // list --watch: refreshed until --timeout.
  const auto start = std::chrono::steady_clock::now();
  run = ctl({"list", "--watch", "--interval", "0.3", "--timeout", "1"});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(run.code, 0) << run.err;
  std::size_t tables = 0;
  for (std::size_t at = run.out.find("ID "); at != std::string::npos; at = run.out.find("ID ", at + 1)) ++tables;
  EXPECT_GE(tables, 3u) << run.out;
  EXPECT_LT(seconds, 2.5);

  // delete: the newest one (its id is never handed out again), then the
  // first with its artifacts.
  ASSERT_EQ(ctl({"cancel", "exp-000002"}).code, 0);
  run = ctl({"delete", "exp-000002"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out, "exp-000002 deleted (0 artifact file(s), 0 B)\n");
  ASSERT_EQ(ctl({"submit", config_}).out, "exp-000003  cli-test  QUEUED\n");
  run = ctl({"delete", "exp-000001"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(run.out, "exp-000001 deleted (1 artifact file(s), 68.4 KiB)\n");
  EXPECT_FALSE(std::filesystem::exists(dir_.path + "/artifacts/exp-000001"));
  EXPECT_EQ(ctl({"status", "exp-000001"}).code, 1);
  EXPECT_EQ(ctl({"logs", "exp-000001"}).code, 1);
  EXPECT_EQ(ctl({"delete", "exp-000001"}).code, 1);
  // Lines for the deleted experiment are refused, not stored.
  FakeWorker late(address_, v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(late.register_worker().ok());
  EXPECT_EQ(send_logs(late, a.assignment_id(), {"late"}).error_code(), grpc::StatusCode::NOT_FOUND);
}

std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(ControlCommandsSecure, CertsAndTokensMakeTheCredentialsTheTlsFlagsUse) {
  ScratchDir dir("control_tls");
  const std::string certs = dir.path + "/certs";
  auto run = toda({"certs", "--out", certs, "--node", "coordinator,localhost,127.0.0.1", "--node", "ops"});
  ASSERT_EQ(run.code, 0) << run.err;
  run = toda({"token", "--out", dir.path + "/alice.token", "--name", "alice", "--role", "user"});
  ASSERT_EQ(run.code, 0) << run.err;
  const auto entry = run.out.find("  - name: alice");
  ASSERT_NE(entry, std::string::npos) << run.out;
  std::ofstream(dir.path + "/principals.yaml") << "principals:\n  - {name: ops, roles: [admin], certificate: ops}\n"
                                               << run.out.substr(entry);
  std::ofstream(dir.path + "/e.yaml") << "name: tls-test\nstages: [evaluate]\nservice: {trainers: 1, augmenters: 0}\n";

  auto options = loopback_options(dir);
  options.security.cert_file = certs + "/coordinator.pem";
  options.security.key_file = certs + "/coordinator-key.pem";
  options.security.ca_file = certs + "/ca.pem";
  options.principals_file = dir.path + "/principals.yaml";
  server::CoordinatorServer server(options);
  const std::vector<std::string> tls = {"--coordinator", server.target(), "--tls-ca", certs + "/ca.pem"};

  run = toda(joined({"submit", dir.path + "/e.yaml", "--token-file", dir.path + "/alice.token"}, tls));
  ASSERT_EQ(run.code, 0) << run.err;
  run = toda(joined({"list", "--tls-cert", certs + "/ops.pem", "--tls-key", certs + "/ops-key.pem"}, tls));
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("OWNER"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("alice"), std::string::npos) << run.out;
  run = toda(joined({"cancel", "exp-000001"}, tls));  // TLS, but nobody
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("UNAUTHENTICATED"), std::string::npos) << run.err;
  run = toda({"list", "--coordinator", server.target(), "--connect-timeout", "2"});  // plaintext to a TLS port
  EXPECT_EQ(run.code, 2) << run.err;
  rpc::set_process_security({});
}

}  // namespace
}  // namespace toda::client
