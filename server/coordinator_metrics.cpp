#include "server/coordinator_metrics.h"

#include <google/protobuf/descriptor.h>

#include <algorithm>
#include <cctype>
#include <sstream>
#include <stdexcept>

#include "proto/rpc_host.h"
#include "server/coordinator_error.h"
#include "server/experiment_state.h"
#include "server/metrics_endpoint.h"
#include "server/process_metrics.h"

namespace toda::server {

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

const prometheus::Histogram::BucketBoundaries& rpc_buckets() {
  static const prometheus::Histogram::BucketBoundaries buckets = {
      0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60};
  return buckets;
}

}  // namespace

std::string metric_label(v1::ExperimentState state) { return lower(state_name(state)); }

std::string metric_label(v1::WorkerRole role) {
  switch (role) {
    case v1::WORKER_ROLE_TRAINER: return "trainer";
    case v1::WORKER_ROLE_AUGMENTER: return "augmenter";
    default: return "unspecified";
  }
}

std::string metric_label(v1::WorkerState state) {
  switch (state) {
    case v1::WORKER_STATE_IDLE: return "idle";
    case v1::WORKER_STATE_BUSY: return "busy";
    case v1::WORKER_STATE_LOST: return "lost";
    default: return "unspecified";
  }
}

CoordinatorMetrics::CoordinatorMetrics()
    : registry_(std::make_shared<prometheus::Registry>()),
      experiments_(prometheus::BuildGauge()
                       .Name("toda_experiments")
                       .Help("Experiments known to the coordinator, by state")
                       .Register(*registry_)),
      workers_(prometheus::BuildGauge()
                   .Name("toda_workers")
                   .Help("Registered workers, by role and lease state")
                   .Register(*registry_)),
      rpc_duration_(prometheus::BuildHistogram()
                        .Name("toda_rpc_duration_seconds")
                        .Help("Time spent in each coordinator RPC (streams and long polls: the call's lifetime)")
                        .Register(*registry_)),
      rpc_requests_(prometheus::BuildCounter()
                        .Name("toda_rpc_requests_total")
                        .Help("Coordinator RPCs finished, by method and gRPC status code")
                        .Register(*registry_)),
      rpc_in_flight_(prometheus::BuildGauge()
                         .Name("toda_rpc_in_flight")
                         .Help("Coordinator RPCs being handled now, by service and method")
                         .Register(*registry_)),
      rpc_open_streams_(prometheus::BuildGauge()
                            .Name("toda_rpc_open_streams")
                            .Help("Server streams of the coordinator open now, by service and method")
                            .Register(*registry_)),
      log_lines_(prometheus::BuildCounter()
                     .Name("toda_log_lines_total")
                     .Help("Worker log lines stored by the coordinator")
                     .Register(*registry_)),
      log_lines_dropped_(prometheus::BuildCounter()
                             .Name("toda_log_lines_dropped_total")
                             .Help("Worker log lines dropped: the oldest beyond an experiment's cap, or by a "
                                   "worker whose queue was full")
                             .Register(*registry_)) {
  log_lines_.Add({});
  log_lines_dropped_.Add({{"reason", "cap"}});
  log_lines_dropped_.Add({{"reason", "worker_queue"}});
  set_experiments({});
  set_workers({});
  // The methods come from the services' descriptors, so a new RPC has its
  // series (at 0 from the start) without an edit here.
  for (const auto* descriptor : {v1::Experiment::descriptor()->file()->FindServiceByName("Experiments"),
                                 v1::Worker::descriptor()->file()->FindServiceByName("Workers")}) {
    if (!descriptor) throw std::logic_error("the toda.v1 service descriptors are missing");
    for (int i = 0; i < descriptor->method_count(); ++i) {
      const auto* m = descriptor->method(i);
      const prometheus::Labels labels{{"service", descriptor->full_name()}, {"method", m->name()}};
      rpc_duration_.Add({{"method", m->name()}}, rpc_buckets());
      rpc_requests_.Add({{"method", m->name()}, {"code", "OK"}});
      MethodSeries& series = methods_[m->name()];
      series.in_flight = &rpc_in_flight_.Add(labels);
      if (m->server_streaming()) series.open_streams = &rpc_open_streams_.Add(labels);
    }
  }
}

CoordinatorMetrics::~CoordinatorMetrics() = default;

void CoordinatorMetrics::set_experiments(const std::map<v1::ExperimentState, int>& counts) {
  for (int v = v1::EXPERIMENT_STATE_QUEUED; v <= v1::EXPERIMENT_STATE_CANCELLED; ++v) {
    const auto state = static_cast<v1::ExperimentState>(v);
    const auto it = counts.find(state);
    experiments_.Add({{"state", metric_label(state)}}).Set(it == counts.end() ? 0 : it->second);
  }
}

void CoordinatorMetrics::set_workers(const std::map<std::pair<v1::WorkerRole, v1::WorkerState>, int>& counts) {
  for (const auto role : {v1::WORKER_ROLE_TRAINER, v1::WORKER_ROLE_AUGMENTER}) {
    for (const auto state : {v1::WORKER_STATE_IDLE, v1::WORKER_STATE_BUSY, v1::WORKER_STATE_LOST}) {
      const auto it = counts.find({role, state});
      workers_.Add({{"role", metric_label(role)}, {"state", metric_label(state)}})
          .Set(it == counts.end() ? 0 : it->second);
    }
  }
}

void CoordinatorMetrics::observe_rpc(const std::string& method, grpc::StatusCode code, double seconds) {
  rpc_duration_.Add({{"method", method}}, rpc_buckets()).Observe(seconds);
  rpc_requests_.Add({{"method", method}, {"code", rpc::status_code_name(code)}}).Increment();
}

CoordinatorMetrics::OpenRpc::OpenRpc(CoordinatorMetrics* metrics, const std::string& method)
    : in_flight_(nullptr), stream_(nullptr) {
  if (!metrics) return;
  const auto it = metrics->methods_.find(method);
  if (it == metrics->methods_.end()) return;
  in_flight_ = it->second.in_flight;
  stream_ = it->second.open_streams;
  if (in_flight_) in_flight_->Increment();
  if (stream_) stream_->Increment();
}

CoordinatorMetrics::OpenRpc::~OpenRpc() {
  if (in_flight_) in_flight_->Decrement();
  if (stream_) stream_->Decrement();
}

void CoordinatorMetrics::count_log_lines(std::int64_t stored, std::int64_t dropped_by_cap,
                                         std::int64_t dropped_by_worker) {
  if (stored > 0) log_lines_.Add({}).Increment(static_cast<double>(stored));
  if (dropped_by_cap > 0) log_lines_dropped_.Add({{"reason", "cap"}}).Increment(static_cast<double>(dropped_by_cap));
  if (dropped_by_worker > 0) {
    log_lines_dropped_.Add({{"reason", "worker_queue"}}).Increment(static_cast<double>(dropped_by_worker));
  }
}

int CoordinatorMetrics::expose(const std::string& host, int port, const MetricsAccess& access) {
  endpoint_ = std::make_unique<MetricsEndpoint>(host, port, registry_, access);
  return endpoint_->port();
}

std::string CoordinatorMetrics::text() const { return exposition_text(*registry_); }

}  // namespace toda::server
