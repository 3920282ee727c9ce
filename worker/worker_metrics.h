// Every Prometheus metric a trainer or augmentation worker exports, defined
// in one place (base units, toda_ prefix; deploy/grafana's dashboard reads
// these names):
//
//   trainer
//     toda_trainer_loss                      gauge: loss of the last step
//     toda_trainer_step                      gauge: global steps done in the current stage
//     toda_trainer_samples_total             counter: samples this rank trained on
//     toda_trainer_step_seconds              histogram: wall time of each optimizer step
//     toda_trainer_step_data_wait_seconds    histogram: a step's wait for its streamed samples
//     toda_trainer_step_compute_seconds      histogram: the rest of the step but the exposed all-reduce
//     toda_trainer_step_allreduce_seconds    histogram: a step's exposed gradient all-reduce wait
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
//     toda_rpc_open_streams{service,method}  gauge: StreamBatches calls open now (service
//                                            toda.v1.DataPlane; the coordinator's metric name);
//                                            not labelled by assignment
//
// Every series carries the labels experiment, stage and rank (trainers: the
// rank; augmenters: the index in the group) of the assignment the worker
// runs, and exists from construction on (at 0, the labels empty until the
// first assignment). Cardinality stays bounded: bind() at the start of an
// assignment moves every series to its labels, and removes those of the
// assignment before the previous one. A worker so exports its current
// assignment's series and, until its next one, the previous one's (a
// stream of the previous stage that is still closing may still count into
// them): at most two sets, however many experiments it runs. Every process
// also serves server/process_metrics.h's. Thread-safe (bind() too).
#pragma once

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "toda/v1/experiments.pb.h"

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

// The series of one family that counts now: `m.loss->Set(x)`. bind()
// replaces it while other threads may be counting.
template <typename Metric>
class CurrentSeries {
 public:
  Metric* operator->() const { return series_.load(std::memory_order_acquire); }
  Metric* get() const { return series_.load(std::memory_order_acquire); }
  void set(Metric* series) { series_.store(series, std::memory_order_release); }

 private:
  std::atomic<Metric*> series_{nullptr};
};

// The families whose series follow the current assignment's labels.
class AssignmentSeries {
 public:
  // `current` is set now (to the empty labels' series) and at every bind();
  // `extra` labels (a phase) are kept on each.
  void follow(prometheus::Family<prometheus::Gauge>& family, CurrentSeries<prometheus::Gauge>* current,
              prometheus::Labels extra = {});
  void follow(prometheus::Family<prometheus::Counter>& family, CurrentSeries<prometheus::Counter>* current,
              prometheus::Labels extra = {});
  void follow(prometheus::Family<prometheus::Histogram>& family, CurrentSeries<prometheus::Histogram>* current,
              const prometheus::Histogram::BucketBoundaries& buckets);
  // {experiment, stage, rank}: each family's series for these labels, the
  // previous ones removed.
  void bind(const std::string& experiment, v1::Stage stage, int rank);

 private:
  std::mutex mu_;
  std::vector<std::function<void(const prometheus::Labels&)>> rebind_;
};

struct TrainerMetrics {
  TrainerMetrics();
  void bind(const std::string& experiment, v1::Stage stage, int rank) { series.bind(experiment, stage, rank); }
  MetricsExport exported;
  AssignmentSeries series;
  CurrentSeries<prometheus::Gauge> loss;
  CurrentSeries<prometheus::Gauge> step;
  CurrentSeries<prometheus::Counter> samples;
  CurrentSeries<prometheus::Histogram> step_seconds;
  CurrentSeries<prometheus::Histogram> step_data_wait_seconds;
  CurrentSeries<prometheus::Histogram> step_compute_seconds;
  CurrentSeries<prometheus::Histogram> step_allreduce_seconds;
  CurrentSeries<prometheus::Counter> data_wait_seconds;
  CurrentSeries<prometheus::Counter> allreduce_seconds;
  CurrentSeries<prometheus::Gauge> gpu_memory_bytes;
  CurrentSeries<prometheus::Gauge> gpu_memory_peak_bytes;
  // The series of one phase (toda::model::StepPhase as an int).
  prometheus::Counter& phase(int step_phase) { return *phase_series.at(static_cast<std::size_t>(step_phase)).get(); }
  std::deque<CurrentSeries<prometheus::Counter>> phase_series;
};

struct AugmenterMetrics {
  AugmenterMetrics();
  void bind(const std::string& experiment, v1::Stage stage, int rank) { series.bind(experiment, stage, rank); }
  MetricsExport exported;
  AssignmentSeries series;
  CurrentSeries<prometheus::Counter> batches;
  CurrentSeries<prometheus::Histogram> augment_seconds;
  CurrentSeries<prometheus::Counter> stream_bytes;
  CurrentSeries<prometheus::Gauge> queue_depth;
  prometheus::Gauge& open_streams;
};

// Counts one open StreamBatches call while it lives; `metrics` may be null.
class OpenStream {
 public:
  explicit OpenStream(AugmenterMetrics* metrics) : metrics_(metrics) {
    if (metrics_) metrics_->open_streams.Increment();
  }
  ~OpenStream() {
    if (metrics_) metrics_->open_streams.Decrement();
  }
  OpenStream(const OpenStream&) = delete;
  OpenStream& operator=(const OpenStream&) = delete;

 private:
  AugmenterMetrics* metrics_;
};

}  // namespace toda::worker
