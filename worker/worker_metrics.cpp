#include "worker/worker_metrics.h"

#include <prometheus/text_serializer.h>

#include <sstream>

#include "model/step_timeline.h"
#include "server/metrics_endpoint.h"

namespace toda::worker {

namespace {

prometheus::Gauge& gauge(prometheus::Registry& r, const std::string& name, const std::string& help) {
  return prometheus::BuildGauge().Name(name).Help(help).Register(r).Add({});
}

prometheus::Counter& counter(prometheus::Registry& r, const std::string& name, const std::string& help) {
  return prometheus::BuildCounter().Name(name).Help(help).Register(r).Add({});
}

prometheus::Histogram& histogram(prometheus::Registry& r, const std::string& name, const std::string& help,
                                 prometheus::Histogram::BucketBoundaries bounds) {
  return prometheus::BuildHistogram().Name(name).Help(help).Register(r).Add({}, std::move(bounds));
}

// Seconds, from 1 ms to about 2 min.
prometheus::Histogram::BucketBoundaries seconds_buckets() {
  return {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120};
}

}  // namespace

std::string metrics_address(const std::string& metrics_host, const std::string& host, int port) {
  const bool wildcard = metrics_host.empty() || metrics_host == "0.0.0.0" || metrics_host == "::" ||
                        metrics_host == "[::]";
  return (wildcard ? host : metrics_host) + ":" + std::to_string(port);
}

MetricsExport::MetricsExport() : registry_(std::make_shared<prometheus::Registry>()) {}
MetricsExport::~MetricsExport() = default;

int MetricsExport::expose(const std::string& host, int port, const std::string& bearer_token) {
  endpoint_ = std::make_unique<server::MetricsEndpoint>(host, port, registry_, server::MetricsAccess{bearer_token});
  return endpoint_->port();
}

std::string MetricsExport::text() const {
  std::ostringstream out;
  prometheus::TextSerializer().Serialize(out, registry_->Collect());
  return out.str();
}

TrainerMetrics::TrainerMetrics()
    : loss(gauge(exported.registry(), "toda_trainer_loss", "Training loss of the last step")),
      step(gauge(exported.registry(), "toda_trainer_step", "Global steps done in the current stage")),
      samples(counter(exported.registry(), "toda_trainer_samples_total", "Samples this rank trained on")),
      step_seconds(histogram(exported.registry(), "toda_trainer_step_seconds", "Wall time of each optimizer step",
                             seconds_buckets())),
      data_wait_seconds(counter(exported.registry(), "toda_trainer_data_wait_seconds_total",
                                "Time blocked waiting for streamed samples")),
      allreduce_seconds(counter(exported.registry(), "toda_trainer_allreduce_seconds_total",
                                "Exposed gradient all-reduce time (waiting for the buckets after backward)")),
      gpu_memory_bytes(gauge(exported.registry(), "toda_trainer_gpu_memory_bytes",
                             "CUDA memory allocated by this process")),
      gpu_memory_peak_bytes(gauge(exported.registry(), "toda_trainer_gpu_memory_peak_bytes",
                                  "High-water mark of the CUDA memory allocated in the current stage")),
      phase_seconds(prometheus::BuildCounter()
                        .Name("toda_trainer_phase_seconds_total")
                        .Help("Training step time per phase (device time on CUDA)")
                        .Register(exported.registry())) {
  for (int i = 0; i < static_cast<int>(model::StepPhase::kCount); ++i)
    phase_series.push_back(&phase_seconds.Add({{"phase", model::to_string(static_cast<model::StepPhase>(i))}}));
}

AugmenterMetrics::AugmenterMetrics()
    : batches(counter(exported.registry(), "toda_augmenter_batches_total", "Step batches streamed")),
      augment_seconds(histogram(exported.registry(), "toda_augmenter_augment_seconds",
                                "Time to build one step batch", seconds_buckets())),
      stream_bytes(counter(exported.registry(), "toda_augmenter_stream_bytes_total", "Tensor bytes streamed")),
      queue_depth(gauge(exported.registry(), "toda_augmenter_queue_depth",
                        "Batches built ahead and waiting to be sent")) {}

}  // namespace toda::worker
