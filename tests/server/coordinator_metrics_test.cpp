// The coordinator's /metrics endpoint, scraped over HTTP on loopback.
#include "server/coordinator_metrics.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <ctime>
#include <fstream>
#include <regex>

#include "server/metrics_endpoint.h"
#include "server/process_metrics.h"
#include "server_test_support.h"

namespace toda::server {
namespace {

using namespace testing_support;

std::string http_request(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    ::close(fd);
    ADD_FAILURE() << "cannot connect to port " << port;
    return "";
  }
  ::send(fd, request.data(), request.size(), 0);
  std::string response;
  char buffer[4096];
  ssize_t n;
  while ((n = ::recv(fd, buffer, sizeof(buffer), 0)) > 0) response.append(buffer, static_cast<std::size_t>(n));
  ::close(fd);
  return response;
}

std::string http_get(int port, const std::string& path) {
  return http_request(port, "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n");
}

// The value of the sample line `series` (exact name and labels); -1 if absent.
double sample(const std::string& text, const std::string& series) {
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.compare(0, series.size(), series) == 0 && line.size() > series.size() && line[series.size()] == ' ') {
      return std::stod(line.substr(series.size() + 1));
    }
  }
  return -1;
}

TEST(CoordinatorMetrics, EveryStateSeriesExistsFromTheStart) {
  CoordinatorMetrics metrics;
  const auto text = metrics.text();
  for (const char* s : {"queued", "targetmix", "pseudo_label", "advmix", "evaluate", "succeeded", "failed", "cancelled"}) {
    EXPECT_EQ(sample(text, std::string("toda_experiments{state=\"") + s + "\"}"), 0) << s;
  }
  for (const char* role : {"trainer", "augmenter"}) {
    for (const char* state : {"idle", "busy", "lost"}) {
      EXPECT_EQ(sample(text, std::string("toda_workers{role=\"") + role + "\",state=\"" + state + "\"}"), 0);
    }
  }
  metrics.set_experiments({{v1::EXPERIMENT_STATE_ADVMIX, 3}});
  EXPECT_EQ(sample(metrics.text(), "toda_experiments{state=\"advmix\"}"), 3);
  EXPECT_EQ(sample(metrics.text(), "toda_experiments{state=\"queued\"}"), 0);
}

TEST(CoordinatorMetrics, ScrapedFromARunningCoordinator) {
  ScratchDir dir("metrics");
  auto options = loopback_options(dir);
  options.metrics_port = 0;
  CoordinatorServer server(options);
  ASSERT_GT(server.metrics_port(), 0);
  auto experiments = v1::Experiments::NewStub(rpc::make_channel(server.target()));
  submit(*experiments, kTinyConfig);
  submit(*experiments, "stages: [evaluate]\nservice: {augmenters: 0}\n");
  {
    v1::GetExperimentRequest request;
    request.set_id("missing");
    v1::Experiment e;
    grpc::ClientContext context;
    EXPECT_EQ(experiments->GetExperiment(with_deadline(context), request, &e).error_code(),
              grpc::StatusCode::NOT_FOUND);
  }
  FakeWorker trainer(server.target(), v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());

  const std::string response = http_get(server.metrics_port(), "/metrics");
  ASSERT_NE(response.find("200 OK"), std::string::npos) << response.substr(0, 200);
  const std::string text = response.substr(response.find("\r\n\r\n") + 4);
  EXPECT_EQ(sample(text, "toda_experiments{state=\"queued\"}"), 1) << text;
  EXPECT_EQ(sample(text, "toda_experiments{state=\"evaluate\"}"), 1);  // the one-trainer stage started
  EXPECT_EQ(sample(text, "toda_workers{role=\"trainer\",state=\"busy\"}"), 1);
  EXPECT_EQ(sample(text, "toda_workers{role=\"trainer\",state=\"idle\"}"), 0);
  EXPECT_EQ(sample(text, "toda_rpc_requests_total{code=\"OK\",method=\"SubmitExperiment\"}"), 2);
  EXPECT_EQ(sample(text, "toda_rpc_requests_total{code=\"NOT_FOUND\",method=\"GetExperiment\"}"), 1);
  EXPECT_EQ(sample(text, "toda_rpc_duration_seconds_count{method=\"SubmitExperiment\"}"), 2);
  EXPECT_EQ(sample(text, "toda_rpc_duration_seconds_bucket{method=\"RegisterWorker\",le=\"+Inf\"}"), 1);
  EXPECT_NE(text.find("# TYPE toda_rpc_duration_seconds histogram"), std::string::npos);
  EXPECT_NE(text.find("# TYPE toda_rpc_requests_total counter"), std::string::npos);
  EXPECT_NE(text.find("# TYPE toda_experiments gauge"), std::string::npos);
  EXPECT_NE(response.find("Content-Type: text/plain; version=0.0.4"), std::string::npos);
  // Every metric name the coordinator exports carries the toda_ prefix,
  // but the standard process collector's.
  std::istringstream lines(text);
  std::string line;
  int toda_samples = 0;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#' || line.compare(0, 8, "process_") == 0) continue;
    EXPECT_EQ(line.compare(0, 5, "toda_"), 0) << line;
    ++toda_samples;
  }
  EXPECT_GT(toda_samples, 14);
}

// The process collector's series, the build, RPCs in flight and open
// streams per service and method, and the log lines stored and dropped.
TEST(CoordinatorMetrics, ProcessBuildOpenCallsAndLogLines) {
  ScratchDir dir("metrics_process");
  auto options = loopback_options(dir);
  options.metrics_port = 0;
  options.coordinator.max_log_lines_per_experiment = 3;
  CoordinatorServer server(options);
  set_process_build_info("9.9.9", "abc1234");
  const auto scrape = [&] {
    const std::string response = http_get(server.metrics_port(), "/metrics");
    return response.substr(response.find("\r\n\r\n") + 4);
  };
  std::string text = scrape();
  EXPECT_EQ(sample(text, "toda_build_info{commit=\"abc1234\",version=\"9.9.9\"}"), 1) << text;
  EXPECT_GT(sample(text, "process_resident_memory_bytes"), 1e6);
  EXPECT_GT(sample(text, "process_virtual_memory_bytes"), sample(text, "process_resident_memory_bytes"));
  EXPECT_GT(sample(text, "process_open_fds"), 3);
  EXPECT_GT(sample(text, "process_max_fds"), sample(text, "process_open_fds"));
  EXPECT_GE(sample(text, "process_cpu_seconds_total"), 0);
  const double start = sample(text, "process_start_time_seconds");
  const double now = static_cast<double>(std::time(nullptr));
  EXPECT_GT(start, now - 24 * 3600);
  EXPECT_LE(start, now + 1);
  EXPECT_NE(text.find("# TYPE process_cpu_seconds_total counter"), std::string::npos);
  for (const char* m : {"SubmitExperiment", "StreamLogs", "DownloadArtifact", "RetryExperiment"}) {
    EXPECT_EQ(sample(text, std::string("toda_rpc_in_flight{method=\"") + m + "\",service=\"toda.v1.Experiments\"}"), 0)
        << m;
  }
  EXPECT_EQ(sample(text, "toda_rpc_in_flight{method=\"SendLogs\",service=\"toda.v1.Workers\"}"), 0);
  EXPECT_EQ(sample(text, "toda_rpc_open_streams{method=\"WatchExperiment\",service=\"toda.v1.Experiments\"}"), 0);
  EXPECT_EQ(sample(text, "toda_rpc_open_streams{method=\"SubmitExperiment\",service=\"toda.v1.Experiments\"}"), -1);
  EXPECT_EQ(sample(text, "toda_log_lines_dropped_total{reason=\"cap\"}"), 0);

  // An open watch is in flight and an open stream until it ends.
  auto experiments = v1::Experiments::NewStub(rpc::make_channel(server.target()));
  const auto id = submit(*experiments, "stages: [evaluate]\nservice: {augmenters: 0}\n").experiment().id();
  grpc::ClientContext watch_context;
  v1::WatchExperimentRequest watch_request;
  watch_request.set_id(id);
  auto watch = experiments->WatchExperiment(&watch_context, watch_request);
  v1::ExperimentEvent snapshot;
  ASSERT_TRUE(watch->Read(&snapshot));
  text = scrape();
  EXPECT_EQ(sample(text, "toda_rpc_open_streams{method=\"WatchExperiment\",service=\"toda.v1.Experiments\"}"), 1);
  EXPECT_EQ(sample(text, "toda_rpc_in_flight{method=\"WatchExperiment\",service=\"toda.v1.Experiments\"}"), 1);
  watch_context.TryCancel();
  (void)watch->Finish();
  for (int i = 0; i < 50 && sample(text, "toda_rpc_open_streams{method=\"WatchExperiment\",service=\"toda.v1.Experiments\"}") != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    text = scrape();
  }
  EXPECT_EQ(sample(text, "toda_rpc_open_streams{method=\"WatchExperiment\",service=\"toda.v1.Experiments\"}"), 0);

  // Five lines against a cap of three, and four the worker's queue dropped.
  FakeWorker trainer(server.target(), v1::WORKER_ROLE_TRAINER);
  ASSERT_TRUE(trainer.register_worker().ok());
  const auto a = trainer.take_assignment();
  v1::SendLogsRequest request;
  request.set_worker_id(trainer.id());
  request.set_generation(trainer.generation());
  request.set_assignment_id(a.assignment_id());
  request.set_dropped_lines(4);
  for (int i = 0; i < 5; ++i) {
    auto* line = request.add_lines();
    line->set_level("info");
    line->set_text("line " + std::to_string(i));
  }
  v1::SendLogsResponse sent;
  grpc::ClientContext send_context;
  ASSERT_TRUE(trainer.stub().SendLogs(with_deadline(send_context), request, &sent).ok());
  EXPECT_EQ(sent.accepted(), 5);
  text = scrape();
  EXPECT_EQ(sample(text, "toda_log_lines_total"), 5) << text;
  EXPECT_EQ(sample(text, "toda_log_lines_dropped_total{reason=\"cap\"}"), 2);
  EXPECT_EQ(sample(text, "toda_log_lines_dropped_total{reason=\"worker_queue\"}"), 4);
  EXPECT_EQ(sample(text, "toda_rpc_requests_total{code=\"OK\",method=\"SendLogs\"}"), 1);
  v1::StreamLogsRequest logs_request;
  logs_request.set_id(id);
  grpc::ClientContext logs_context;
  auto logs = experiments->StreamLogs(with_deadline(logs_context), logs_request);
  v1::LogBatch batch;
  std::vector<std::string> kept;
  std::int64_t dropped = 0;
  while (logs->Read(&batch)) {
    for (const auto& l : batch.lines()) kept.push_back(l.text());
    dropped = batch.dropped_lines();
  }
  ASSERT_TRUE(logs->Finish().ok());
  EXPECT_EQ(kept, (std::vector<std::string>{"line 2", "line 3", "line 4"}));  // the oldest went
  EXPECT_EQ(dropped, 6);
  EXPECT_EQ(sample(scrape(), "toda_rpc_open_streams{method=\"StreamLogs\",service=\"toda.v1.Experiments\"}"), 0);
}

// `toda coordinator --metrics-token-file`: the coordinator's own /metrics
// answers only scrapes that send the file's token.
TEST(CoordinatorMetrics, ACoordinatorWithATokenFileServesOnlyItsHolders) {
  ScratchDir dir("metrics_coordinator_token");
  const std::string token_file = dir.path + "/metrics.token";
  std::ofstream(token_file) << "coordinator-scrape-token\n";
  auto options = loopback_options(dir);
  options.metrics_port = 0;
  options.metrics_token_file = token_file;
  CoordinatorServer server(options);
  ASSERT_GT(server.metrics_port(), 0);
  const auto scrape = [&](const std::string& headers) {
    return http_request(server.metrics_port(), "GET /metrics HTTP/1.0\r\nHost: 127.0.0.1\r\n" + headers + "\r\n");
  };
  EXPECT_NE(scrape("").find("401"), std::string::npos);
  EXPECT_NE(scrape("Authorization: Bearer not-it\r\n").find("403"), std::string::npos);
  const std::string served = scrape("Authorization: Bearer coordinator-scrape-token\r\n");
  EXPECT_NE(served.find("200 OK"), std::string::npos) << served.substr(0, 200);
  EXPECT_NE(served.find("toda_experiments{state=\"queued\"}"), std::string::npos);
  // A token file that cannot be read stops the coordinator from starting.
  auto broken = loopback_options(dir);
  broken.metrics_port = 0;
  broken.metrics_token_file = dir.path + "/missing.token";
  EXPECT_THROW(CoordinatorServer{broken}, std::runtime_error);
}

TEST(MetricsEndpoint, AnswersOnlyMetricsAndSurvivesASilentClient) {
  auto registry = std::make_shared<prometheus::Registry>();
  prometheus::BuildCounter().Name("toda_test_total").Help("test").Register(*registry).Add({}).Increment(3);
  MetricsEndpoint endpoint("127.0.0.1", 0, registry);
  ASSERT_GT(endpoint.port(), 0);
  EXPECT_NE(http_get(endpoint.port(), "/metrics").find("toda_test_total 3"), std::string::npos);
  EXPECT_NE(http_get(endpoint.port(), "/metrics?x=1").find("200 OK"), std::string::npos);
  EXPECT_NE(http_get(endpoint.port(), "/other").find("404"), std::string::npos);
  EXPECT_NE(http_request(endpoint.port(), "POST /metrics HTTP/1.0\r\n\r\n").find("405"), std::string::npos);
  // A client that connects and says nothing is dropped; the next scrape works.
  const int silent = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(endpoint.port()));
  ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  ASSERT_EQ(::connect(silent, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  EXPECT_NE(http_get(endpoint.port(), "/metrics").find("toda_test_total 3"), std::string::npos);
  ::close(silent);
  // A port in use is refused with the address in the message.
  try {
    MetricsEndpoint clash("127.0.0.1", endpoint.port(), registry);
    FAIL() << "bound a port in use";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(endpoint.port())), std::string::npos);
  }
  EXPECT_THROW(MetricsEndpoint("no-such-host.invalid", 0, registry), std::runtime_error);
}

TEST(MetricsEndpoint, WithATokenAnswersOnlyScrapesThatSendIt) {
  auto registry = std::make_shared<prometheus::Registry>();
  prometheus::BuildCounter().Name("toda_test_total").Help("test").Register(*registry).Add({}).Increment(3);
  ScratchDir dir("metrics_token");
  const std::string token_file = dir.path + "/metrics.token";
  std::ofstream(token_file) << "  s3cret-Token \n";
  const std::string token = read_metrics_token(token_file);
  EXPECT_EQ(token, "s3cret-Token");
  MetricsEndpoint endpoint("127.0.0.1", 0, registry, MetricsAccess{token});
  const auto scrape = [&](const std::string& headers) {
    return http_request(endpoint.port(), "GET /metrics HTTP/1.0\r\nHost: 127.0.0.1\r\n" + headers + "\r\n");
  };
  const std::string anonymous = scrape("");
  EXPECT_EQ(anonymous.rfind("HTTP/1.1 401", 0), 0u) << anonymous;
  EXPECT_NE(anonymous.find("WWW-Authenticate: Bearer"), std::string::npos);
  EXPECT_EQ(anonymous.find("toda_test_total"), std::string::npos);
  for (const char* other_scheme : {"Basic dXNlcjpwYXNz", "Bearer", "s3cret-Token"}) {
    const std::string refused = scrape(std::string("Authorization: ") + other_scheme + "\r\n");
    EXPECT_EQ(refused.rfind("HTTP/1.1 401", 0), 0u) << other_scheme << ": " << refused;
  }
  for (const char* wrong : {"s3cret-Toke", "s3cret-Tokenn", "S3CRET-TOKEN", "x"}) {
    const std::string refused = scrape(std::string("Authorization: Bearer ") + wrong + "\r\n");
    EXPECT_EQ(refused.rfind("HTTP/1.1 403", 0), 0u) << wrong << ": " << refused;
    EXPECT_EQ(refused.find("toda_test_total"), std::string::npos);
  }
  const std::string served = scrape("authorization: Bearer s3cret-Token\r\n");  // header names are case-insensitive
  EXPECT_EQ(served.rfind("HTTP/1.1 200", 0), 0u) << served;
  EXPECT_NE(served.find("toda_test_total 3"), std::string::npos);
  // Without a token file's token nothing is served at all.
  std::ofstream(dir.path + "/empty.token") << "\n";
  EXPECT_THROW(read_metrics_token(dir.path + "/empty.token"), std::runtime_error);
  EXPECT_THROW(read_metrics_token(dir.path + "/missing.token"), std::runtime_error);
}

}  // namespace
}  // namespace toda::server
