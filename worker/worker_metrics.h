// Every Prometheus metric a trainer or augmentation worker exports, defined
// in one place (base units, toda_ prefix; deploy/grafana's dashboard reads
// these names):
//
//   trainer
//     toda_trainer_loss                      gauge: loss of the last step
//     toda_trainer_step                      gauge: global steps done in the current stage
//     toda_trainer_samples_total             counter: samples this rank trained on
//     toda_trainer_step_seconds              histogram: wall time of each optimizer step
//     toda_trainer_data_wait_seconds_total   counter: time blocked waiting for streamed samples
//     toda_trainer_allreduce_seconds_total   counter: exposed gradient all-reduce time (in wait())
//     toda_trainer_gpu_memory_bytes          gauge: CUDA memory allocated by this process (0 on CPU)
//     toda_trainer_gpu_memory_peak_bytes     gauge: its high-water mark in the current stage
//     toda_trainer_phase_seconds_total{phase}  counter: step time per phase (model/step_timeline.h:
//                                            data_wait, collate, host_to_device, forward, backward,
//                                            all_reduce, optimizer; device time on CUDA)
//   augmenter
//     toda_augmenter_batches_total           counter: step batches streamed
//     toda_augmenter_augment_seconds         histogram: time to build one step batch
//     toda_augmenter_stream_bytes_total      counter: tensor bytes streamed
//     toda_augmenter_queue_depth             gauge: batches built ahead, waiting to be sent
//
// Every series exists from construction on (at 0). Thread-safe.
#pragma once

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <memory>
#include <string>
#include <vector>

namespace toda::server {
class MetricsEndpoint;
}

namespace toda::worker {

// host:port of a /metrics endpoint bound to `metrics_host` for the
// coordinator's records: a wildcard address (0.0.0.0, ::, empty) is named by
// `host`, the worker's address.
std::string metrics_address(const std::string& metrics_host, const std::string& host, int port);

// A registry and its optional /metrics endpoint.
class MetricsExport {
 public:
  MetricsExport();
  ~MetricsExport();
  MetricsExport(const MetricsExport&) = delete;
  MetricsExport& operator=(const MetricsExport&) = delete;
  // Serves /metrics on host:port (0 picks a free port); returns the port.
  // A non-empty `bearer_token` is required of every scrape
  // (server/metrics_endpoint.h). Throws std::runtime_error when it cannot bind.
  int expose(const std::string& host, int port, const std::string& bearer_token = "");
  // The exposition text, as a scrape returns it.
  std::string text() const;
  prometheus::Registry& registry() { return *registry_; }

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<server::MetricsEndpoint> endpoint_;
};

struct TrainerMetrics {
  TrainerMetrics();
  MetricsExport exported;
  prometheus::Gauge& loss;
  prometheus::Gauge& step;
  prometheus::Counter& samples;
  prometheus::Histogram& step_seconds;
  prometheus::Counter& data_wait_seconds;
  prometheus::Counter& allreduce_seconds;
  prometheus::Gauge& gpu_memory_bytes;
  prometheus::Gauge& gpu_memory_peak_bytes;
  prometheus::Family<prometheus::Counter>& phase_seconds;
  // The series of one phase (toda::model::StepPhase as an int), made once.
  prometheus::Counter& phase(int step_phase) { return *phase_series.at(static_cast<std::size_t>(step_phase)); }
  std::vector<prometheus::Counter*> phase_series;
};

struct AugmenterMetrics {
  AugmenterMetrics();
  MetricsExport exported;
  prometheus::Counter& batches;
  prometheus::Histogram& augment_seconds;
  prometheus::Counter& stream_bytes;
  prometheus::Gauge& queue_depth;
};

}  // namespace toda::worker
