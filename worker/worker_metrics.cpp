#include "worker/worker_metrics.h"

#include <cctype>

#include "model/step_timeline.h"
#include "server/metrics_endpoint.h"
#include "server/process_metrics.h"

namespace toda::worker {

namespace {

prometheus::Family<prometheus::Gauge>& gauges(prometheus::Registry& r, const std::string& name,
                                              const std::string& help) {
  return prometheus::BuildGauge().Name(name).Help(help).Register(r);
}

prometheus::Family<prometheus::Counter>& counters(prometheus::Registry& r, const std::string& name,
                                                  const std::string& help) {
  return prometheus::BuildCounter().Name(name).Help(help).Register(r);
}

prometheus::Family<prometheus::Histogram>& histograms(prometheus::Registry& r, const std::string& name,
                                                      const std::string& help) {
  return prometheus::BuildHistogram().Name(name).Help(help).Register(r);
}

// "targetmix" for STAGE_TARGETMIX; empty for UNSPECIFIED.
std::string stage_label(v1::Stage stage) {
  if (stage == v1::STAGE_UNSPECIFIED) return "";
  std::string name = v1::Stage_Name(stage);
  name = name.substr(name.find('_') + 1);
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return name;
}

prometheus::Labels with(prometheus::Labels labels, const prometheus::Labels& extra) {
  labels.insert(extra.begin(), extra.end());
  return labels;
}

// Moves `current` to the series of new labels; the series it leaves is
// removed one bind later (a straggler may still count into it).
template <typename Metric, typename Add>
std::function<void(const prometheus::Labels&)> rebinder(prometheus::Family<Metric>& family,
                                                        CurrentSeries<Metric>* current, Add add) {
  auto retired = std::make_shared<Metric*>(nullptr);
  return [&family, current, add, retired](const prometheus::Labels& labels) {
    Metric* previous = current->get();
    Metric* next = &add(family, labels);
    current->set(next);
    if (*retired && *retired != next && *retired != previous) family.Remove(*retired);
    *retired = previous != next ? previous : nullptr;
  };
}

const prometheus::Labels kUnbound = {{"experiment", ""}, {"stage", ""}, {"rank", ""}};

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

void AssignmentSeries::follow(prometheus::Family<prometheus::Gauge>& family, CurrentSeries<prometheus::Gauge>* current,
                              prometheus::Labels extra) {
  std::lock_guard<std::mutex> lock(mu_);
  rebind_.push_back(rebinder(family, current, [extra](auto& f, const prometheus::Labels& l) -> prometheus::Gauge& {
    return f.Add(with(l, extra));
  }));
  rebind_.back()(kUnbound);
}

void AssignmentSeries::follow(prometheus::Family<prometheus::Counter>& family, CurrentSeries<prometheus::Counter>* current,
                              prometheus::Labels extra) {
  std::lock_guard<std::mutex> lock(mu_);
  rebind_.push_back(rebinder(family, current, [extra](auto& f, const prometheus::Labels& l) -> prometheus::Counter& {
    return f.Add(with(l, extra));
  }));
  rebind_.back()(kUnbound);
}

void AssignmentSeries::follow(prometheus::Family<prometheus::Histogram>& family, CurrentSeries<prometheus::Histogram>* current,
                              const prometheus::Histogram::BucketBoundaries& buckets) {
  std::lock_guard<std::mutex> lock(mu_);
  rebind_.push_back(
      rebinder(family, current, [buckets](auto& f, const prometheus::Labels& l) -> prometheus::Histogram& {
        return f.Add(l, buckets);
      }));
  rebind_.back()(kUnbound);
}

void AssignmentSeries::bind(const std::string& experiment, v1::Stage stage, int rank) {
  const prometheus::Labels labels = {
      {"experiment", experiment}, {"stage", stage_label(stage)}, {"rank", std::to_string(rank)}};
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& rebind : rebind_) rebind(labels);
}

MetricsExport::MetricsExport() : registry_(std::make_shared<prometheus::Registry>()) {}
MetricsExport::~MetricsExport() = default;

int MetricsExport::expose(const std::string& host, int port, const std::string& bearer_token) {
  endpoint_ = std::make_unique<server::MetricsEndpoint>(host, port, registry_, server::MetricsAccess{bearer_token});
  return endpoint_->port();
}

std::string MetricsExport::text() const { return server::exposition_text(*registry_); }

TrainerMetrics::TrainerMetrics() {
  auto& r = exported.registry();
  series.follow(gauges(r, "toda_trainer_loss", "Training loss of the last step"), &loss);
  series.follow(gauges(r, "toda_trainer_step", "Global steps done in the current stage"), &step);
  series.follow(counters(r, "toda_trainer_samples_total", "Samples this rank trained on"), &samples);
  series.follow(histograms(r, "toda_trainer_step_seconds", "Wall time of each optimizer step"), &step_seconds,
                seconds_buckets());
  series.follow(histograms(r, "toda_trainer_step_data_wait_seconds",
                           "Time each step waited for its streamed samples"),
                &step_data_wait_seconds, seconds_buckets());
  series.follow(histograms(r, "toda_trainer_step_compute_seconds",
                           "Time of each step outside the sample wait and the exposed all-reduce"),
                &step_compute_seconds, seconds_buckets());
  series.follow(histograms(r, "toda_trainer_step_allreduce_seconds",
                           "Exposed gradient all-reduce time of each step"),
                &step_allreduce_seconds, seconds_buckets());
  series.follow(counters(r, "toda_trainer_data_wait_seconds_total", "Time blocked waiting for streamed samples"),
                &data_wait_seconds);
  series.follow(counters(r, "toda_trainer_allreduce_seconds_total",
                         "Exposed gradient all-reduce time (waiting for the buckets after backward)"),
                &allreduce_seconds);
  series.follow(gauges(r, "toda_trainer_gpu_memory_bytes", "CUDA memory allocated by this process"),
                &gpu_memory_bytes);
  series.follow(gauges(r, "toda_trainer_gpu_memory_peak_bytes",
                       "High-water mark of the CUDA memory allocated in the current stage"),
                &gpu_memory_peak_bytes);
  auto& phases = counters(r, "toda_trainer_phase_seconds_total", "Training step time per phase (device time on CUDA)");
  for (int i = 0; i < static_cast<int>(model::StepPhase::kCount); ++i) phase_series.emplace_back();
  for (std::size_t i = 0; i < phase_series.size(); ++i) {
    series.follow(phases, &phase_series[i], {{"phase", model::to_string(static_cast<model::StepPhase>(i))}});
  }
}

AugmenterMetrics::AugmenterMetrics()
    : open_streams(gauges(exported.registry(), "toda_rpc_open_streams", "Server streams open now, by service and method")
                       .Add({{"service", "toda.v1.DataPlane"}, {"method", "StreamBatches"}})) {
  auto& r = exported.registry();
  series.follow(counters(r, "toda_augmenter_batches_total", "Step batches streamed"), &batches);
  series.follow(histograms(r, "toda_augmenter_augment_seconds", "Time to build one step batch"), &augment_seconds,
                seconds_buckets());
  series.follow(counters(r, "toda_augmenter_stream_bytes_total", "Tensor bytes streamed"), &stream_bytes);
  series.follow(gauges(r, "toda_augmenter_queue_depth", "Batches built ahead and waiting to be sent"), &queue_depth);
}

}  // namespace toda::worker
