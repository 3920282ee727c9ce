// Every Prometheus metric the coordinator exports, defined in one place:
//
//   toda_experiments{state}                  gauge: experiments in each state
//   toda_workers{role,state}                 gauge: registered workers by role and lease state
//   toda_rpc_duration_seconds{method}        histogram: handler time of each RPC (for
//                                            streams and long polls, the call's lifetime)
//   toda_rpc_requests_total{method,code}     counter: finished RPCs by status code
//   toda_rpc_in_flight{service,method}       gauge: RPCs being handled now
//   toda_rpc_open_streams{service,method}    gauge: server streams open now (watch, logs,
//                                            downloads)
//   toda_log_lines_total                     counter: worker log lines stored
//   toda_log_lines_dropped_total{reason}     counter: log lines dropped: "cap" (the oldest
//                                            beyond an experiment's limit), "worker_queue"
//                                            (a worker's full queue)
// and the process metrics of process_metrics.h (process_*, toda_build_info).
//
// Label values are lower case ("queued", "trainer", "idle"); `code` is the
// canonical gRPC name ("OK", "NOT_FOUND"); `service` the full name
// ("toda.v1.Experiments"). Every state, role and method series exists from
// the start (at 0), so dashboards and alerts see them before the first
// experiment. Thread-safe.
#pragma once

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <grpcpp/support/status.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>

#include "server/metrics_endpoint.h"
#include "toda/v1/experiments.pb.h"
#include "toda/v1/workers.pb.h"

namespace toda::server {


class CoordinatorMetrics {
 public:
  CoordinatorMetrics();
  ~CoordinatorMetrics();
  CoordinatorMetrics(const CoordinatorMetrics&) = delete;
  CoordinatorMetrics& operator=(const CoordinatorMetrics&) = delete;

  // Sets every state's gauge; states missing from `counts` are 0.
  void set_experiments(const std::map<v1::ExperimentState, int>& counts);
  void set_workers(const std::map<std::pair<v1::WorkerRole, v1::WorkerState>, int>& counts);
  void observe_rpc(const std::string& method, grpc::StatusCode code, double seconds);
  // Counts an RPC (and, for a server stream, its stream) as open while it
  // lives; `metrics` may be null (then it counts nothing).
  class OpenRpc {
   public:
    OpenRpc(CoordinatorMetrics* metrics, const std::string& method);
    ~OpenRpc();
    OpenRpc(const OpenRpc&) = delete;
    OpenRpc& operator=(const OpenRpc&) = delete;

   private:
    prometheus::Gauge* in_flight_;
    prometheus::Gauge* stream_;
  };
  void count_log_lines(std::int64_t stored, std::int64_t dropped_by_cap, std::int64_t dropped_by_worker);

  // Serves /metrics on host:port over HTTP (port 0 picks a free one; see
  // metrics_endpoint.h), to the holders of access's token when it has one,
  // and returns the bound port. Throws std::runtime_error when it cannot
  // bind.
  int expose(const std::string& host, int port, const MetricsAccess& access = {});
  // The exposition text, as a scrape would return it.
  std::string text() const;

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Gauge>& experiments_;
  prometheus::Family<prometheus::Gauge>& workers_;
  prometheus::Family<prometheus::Histogram>& rpc_duration_;
  prometheus::Family<prometheus::Counter>& rpc_requests_;
  prometheus::Family<prometheus::Gauge>& rpc_in_flight_;
  prometheus::Family<prometheus::Gauge>& rpc_open_streams_;
  prometheus::Family<prometheus::Counter>& log_lines_;
  prometheus::Family<prometheus::Counter>& log_lines_dropped_;
  // Every method of the coordinator's services: its in-flight series, and
  // its stream series when it is a server stream (else null).
  struct MethodSeries {
    prometheus::Gauge* in_flight = nullptr;
    prometheus::Gauge* open_streams = nullptr;
  };
  std::map<std::string, MethodSeries> methods_;
  std::unique_ptr<MetricsEndpoint> endpoint_;
};

// The label value of a state, role or worker state ("pseudo_label", "augmenter", "lost").
std::string metric_label(v1::ExperimentState state);
std::string metric_label(v1::WorkerRole role);
std::string metric_label(v1::WorkerState state);

}  // namespace toda::server
