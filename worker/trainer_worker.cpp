#include "worker/trainer_worker.h"

#include <ATen/ops/empty.h>
#include <ATen/ops/tensor.h>
#include <c10/core/GradMode.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#ifdef TODA_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#endif

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <thread>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/zip_integrity.h"
#include "model/step_timeline.h"
#include "model/synced_batch_norm.h"
#include "server/metrics_endpoint.h"
#include "worker/failure_class.h"
#include "worker/process_group.h"
#include "worker/service_stage.h"
#include "worker/streamed_sample_source.h"
#include "worker/log_shipper.h"
#include "worker/worker_metrics.h"
#include "worker/worker_session.h"

namespace toda::worker {

namespace {

using Clock = std::chrono::steady_clock;
using stages::ExperimentStage;

// How long a rank that failed with a peer's symptom waits before reporting.
constexpr auto kPeerSymptomDelay = std::chrono::seconds(3);

// The assignment was aborted (coordinator, lost lease or a stop request).
class Aborted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

bool stop_requested(const TrainerWorkerOptions& o) { return o.stop && o.stop->load(); }

// The assignment is to end now: the worker is stopping or the coordinator aborted it.
bool assignment_stopped(const WorkerSession& session, const v1::Assignment& a, const TrainerWorkerOptions& o) {
  return stop_requested(o) || session.aborted(a.assignment_id());
}

v1::Artifact artifact(v1::ArtifactKind kind, const std::string& uri, std::int64_t step, bool final) {
  v1::Artifact a;
  a.set_kind(kind);
  a.set_uri(uri);
  a.set_step(step);
  a.set_final(final);
  return a;
}

double gpu_memory_bytes(const std::string& device) {
#ifdef TODA_WITH_CUDA
  if (device.rfind("cuda", 0) == 0 && torch::cuda::is_available()) {
    const c10::Device d(device);
    const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(d.has_index() ? d.index() : 0);
    return static_cast<double>(stats.allocated_bytes[0].current);
  }
#else
  (void)device;
#endif
  return 0;
}

// Rank 0's weights and buffers on every rank, so the group starts equal.
void broadcast_module_state(model::CenterPointImpl& model, ProcessGroup& group) {
  c10::NoGradGuard no_grad;
  for (auto& p : model.parameters()) {
    at::Tensor t = p.detach();
    group.broadcast({t}, 0);
  }
  for (auto& b : model.buffers()) {
    if (!b.defined() || b.numel() == 0) continue;
    at::Tensor t = b.detach();
    group.broadcast({t}, 0);
  }
}

// A previous attempt's checkpoint at `step` into `checkpoint_dir`, as the
// trainer's resume expects it (latest.pt and latest.json).
void adopt_checkpoint(const v1::Assignment& a, const std::string& checkpoint_dir) {
  for (const auto& in : a.inputs()) {
    if (in.kind() != v1::ARTIFACT_KIND_CHECKPOINT || in.stage() != a.stage() || in.step() != a.start_step()) continue;
    const std::string dir = std::filesystem::path(in.uri()).parent_path().string();
    // The coordinator picked a checkpoint that verified; check again, on
    // this node, before adopting it: a damaged one fails the attempt naming
    // its file (not latest.pt), and the retry falls back to an older one.
    toda::data::verify_zip_archive(in.uri());
    std::filesystem::create_directories(checkpoint_dir);
    toda::data::copy_file_atomically(in.uri(), stages::latest_checkpoint_path(checkpoint_dir));
    // The previous attempt's latest.json describes its newest checkpoint,
    // which may be newer than the one the coordinator registered (a rank
    // died between writing and reporting it): keep its run identity, name
    // the adopted step.
    std::ifstream state_in(dir + "/latest.json");
    nlohmann::json state = nlohmann::json::parse(state_in, nullptr, /*allow_exceptions=*/false);
    if (!state.is_object()) throw std::runtime_error("resume: " + dir + "/latest.json is missing or not JSON");
    state["step"] = a.start_step();
    state["checkpoint"] = std::filesystem::path(in.uri()).filename().string();
    state.erase("epoch");
    state.erase("wall_s");  // the training log's time at that step is used instead
    toda::data::write_file_atomically(checkpoint_dir + "/latest.json", state.dump(2) + "\n");
    spdlog::info("trainer: resuming {} at step {} from {}", a.assignment_id(), a.start_step(), in.uri());
    return;
  }
  throw std::runtime_error("assignment starts at step " + std::to_string(a.start_step()) +
                           " but carries no checkpoint of that step");
}

struct AssignmentOutcome {
  std::vector<v1::Artifact> artifacts;
  std::vector<v1::ResultRow> rows;
  std::optional<v1::StageProfile> profile;
};

// The stage, generation and rank are the assignment's (the coordinator sets them).
v1::StageProfile profile_message(const stages::StageProfile& p) {
  v1::StageProfile m;
  m.set_wall_seconds(p.wall_seconds);
  for (const auto& [name, seconds] : p.phase_seconds) (*m.mutable_phase_seconds())[name] = seconds;
  m.set_steps(p.steps);
  m.set_samples(p.samples);
  m.set_samples_per_second(p.samples_per_second);
  m.set_gpu_memory_peak_bytes(p.gpu_memory_peak_bytes);
  m.set_device_timed(p.device_timed);
  return m;
}

class TrainingRun {
 public:
  TrainingRun(WorkerSession& session, const v1::Assignment& a, const TrainerWorkerOptions& o, TrainerMetrics& m,
              const stages::ExperimentConfig& config, ExperimentStage stage)
      : session_(session), a_(a), o_(o), m_(m), config_(config), stage_(stage) {}

  AssignmentOutcome run() {
    const bool cuda = config_.device.rfind("cuda", 0) == 0;
    RendezvousSpec spec;
    spec.host = a_.rendezvous().host();
    spec.port = a_.rendezvous().port();
    spec.prefix = a_.rendezvous().prefix();
    spec.rank = a_.rank();
    spec.world_size = a_.world_size();
    spec.timeout = o_.collective_timeout;
    // A peer that stops answering (SIGSTOP, a partition) must not hold this
    // rank until the timeout once the coordinator has aborted the attempt.
    spec.interrupt = [this] { return assignment_stopped(session_, a_, o_); };
    group_ = ProcessGroup::join(spec, cuda ? CollectiveBackend::kNccl : CollectiveBackend::kGloo,
                                cuda ? o_.cuda_device : -1);
    if (a_.augmenter_endpoints_size() == 0)
      throw std::invalid_argument("stage " + std::string(stages::to_string(stage_)) +
                                  ": no augmenters stream to this rank (set service.augmenters >= 1)");
    const stages::StageTraining& training = stage_training(config_, stage_);
    StreamedSourceOptions so;
    so.experiment_id = a_.experiment_id();
    so.stage = static_cast<int>(a_.stage());
    for (const auto& e : a_.augmenter_endpoints()) so.endpoints.push_back(e.data_address());
    so.rank = a_.rank();
    so.world_size = a_.world_size();
    so.global_batch = training.batch_size;
    so.seed = config_.seed;
    so.epochs = training.epochs;
    so.start_step = a_.start_step();
    so.end_step = a_.end_step();
    // Augmenter k serves blocks k, k+K, ...: unless a block of every
    // augmenter may be buffered at once, only the augmenter of the current
    // block works and the rank waits for it.
    so.max_steps_ahead = std::max(so.max_steps_ahead, static_cast<int>(so.endpoints.size()) * so.block_steps);
    // An abort must not leave the rank reopening a dead stream until the
    // connect timeout: the source closes its streams and wakes the step.
    so.cancelled = [this] { return assignment_stopped(session_, a_, o_); };
    samples_ = std::make_unique<StreamedSampleSource>(so);

    const std::string checkpoint_dir = a_.output_dir() + "/checkpoints";
    stages::StageRuntime rt;
    rt.rank = a_.rank();
    rt.world_size = a_.world_size();
    rt.progress = a_.rank() == 0 ? stages::ProgressStyle::kLines : stages::ProgressStyle::kNone;
    rt.resume = a_.start_step() > 0;
    if (rt.resume) adopt_checkpoint(a_, checkpoint_dir);
    rt.hooks.after_backward = [this] {
      if (buckets_) buckets_->wait();
    };
    // The loss normalisers (positive cells, objects) summed over the group,
    // so that the averaged gradient is the global batch's (a few floats per
    // step; Gloo reduces host tensors, NCCL device ones).
    rt.hooks.normalisation.world_size = a_.world_size();
    rt.hooks.normalisation.sum_over_ranks = [this](at::Tensor& counts) { sum_over_group(counts); };
    rt.on_step = [this](const stages::StepProgress& p) { on_step(p); };
    // A checkpoint the coordinator has not acknowledged may be the one the
    // next attempt resumes from: the rotation keeps it.
    rt.checkpoint_acknowledged = [this](const std::string& path) {
      if (!registered_.count(path)) return false;
      for (const auto& queued : session_.undelivered(a_.assignment_id()))
        if (queued.uri() == path) return false;
      return true;
    };
    if (o_.check_parameters) {
      hashes_.open(a_.output_dir() + "/parameter_hashes_rank" + std::to_string(a_.rank()) + ".jsonl",
                   std::ios::trunc);
    }
    last_step_ = Clock::now();
    const StageInputs inputs = stage_inputs(a_);
    const stages::TrainedStage out =
        train_stage(config_, stage_, *samples_, inputs, checkpoint_dir, rt, [this](model::CenterPointImpl& model) {
          broadcast_module_state(model, *group_);
          if (config_.sync_batchnorm && group_->world_size() > 1) {
            const int layers = model::enable_batch_norm_sync(model, [this](at::Tensor& moments) {
              sum_over_group(moments);
            });
            spdlog::info("trainer: {} BatchNorm layer(s) synchronised over {} ranks", layers, group_->world_size());
          }
          params_ = model.parameters();
          buckets_ = std::make_unique<GradientBuckets>(params_, *group_, o_.buckets);
          spdlog::info("trainer: {} gradient bucket(s) over {} parameters", buckets_->layout().size(), params_.size());
        });
    {  // what the GPU machine's numbers in bench/RESULTS.md come from
      const StreamStats st = samples_->stats();
      const double wall = out.summary.wall_seconds > 0 ? out.summary.wall_seconds : 1e-9;
      spdlog::info(
          "trainer: rank {} {}: {} steps in {:.1f} s; stream {:.2f} MB/s, {:.2f} batches/s; data wait {:.1f} s "
          "({:.1f} % of the wall time); exposed all-reduce {:.2f} s ({:.1f} %); steady step {:.1f} ms (median "
          "after {} warm-up steps)",
          a_.rank(), stages::to_string(stage_), out.summary.steps_done - out.summary.resumed_from_step, wall,
          static_cast<double>(st.bytes) / 1e6 / wall, static_cast<double>(st.batches) / wall, st.wait_seconds,
          100.0 * st.wait_seconds / wall, allreduce_total_, 100.0 * allreduce_total_ / wall,
          1e3 * steady_step_seconds(), warmup_steps());
    }
    buckets_.reset();
    samples_->stop();
    group_->barrier();
    AssignmentOutcome outcome;
    if (a_.rank() == 0)
      outcome.artifacts.push_back(artifact(v1::ARTIFACT_KIND_CHECKPOINT, out.checkpoint, out.summary.steps_done, true));
    outcome.profile = profile_message(out.summary.profile);
    m_.gpu_memory_peak_bytes->Set(static_cast<double>(out.summary.profile.gpu_memory_peak_bytes));
    flush_report(last_progress_, true);
    return outcome;
  }

 private:
  // The first steps carry one-time costs (CUDA kernels' first launches and
  // autotuning, the allocator, the streams' first batches): the steady step
  // time is the median over the steps after them.
  std::size_t warmup_steps() const { return std::min<std::size_t>(3, step_durations_.size() / 2); }
  double steady_step_seconds() const {
    std::vector<double> steady(step_durations_.begin() + static_cast<std::ptrdiff_t>(warmup_steps()),
                               step_durations_.end());
    if (steady.empty()) return 0.0;
    std::nth_element(steady.begin(), steady.begin() + static_cast<std::ptrdiff_t>(steady.size() / 2), steady.end());
    return steady[steady.size() / 2];
  }

  void on_step(const stages::StepProgress& p) {
    const auto now = Clock::now();
    const double seconds = std::chrono::duration<double>(now - last_step_).count();
    m_.step_seconds->Observe(seconds);
    step_durations_.push_back(seconds);
    last_step_ = now;
    m_.loss->Set(p.loss.total);
    m_.step->Set(static_cast<double>(p.step));
    m_.samples->Increment(static_cast<double>(p.loss.samples));
    const StreamStats stream = samples_->stats();
    const double data_wait = stream.wait_seconds - last_wait_;
    m_.data_wait_seconds->Increment(data_wait);
    last_wait_ = stream.wait_seconds;
    double allreduce = 0;
    if (buckets_) {
      allreduce = buckets_->last_step().wait_seconds;
      m_.allreduce_seconds->Increment(allreduce);
      allreduce_total_ += allreduce;
    }
    // The step's wall time split three ways: waiting for samples, the
    // exposed all-reduce, and the compute in between.
    m_.step_data_wait_seconds->Observe(data_wait);
    m_.step_allreduce_seconds->Observe(allreduce);
    m_.step_compute_seconds->Observe(std::max(0.0, seconds - data_wait - allreduce));
    m_.gpu_memory_bytes->Set(gpu_memory_bytes(config_.device));
    for (std::size_t i = 0; i < p.phase_seconds.size(); ++i) {
      const double delta = p.phase_seconds[i] - last_phase_seconds_[i];
      if (delta > 0) m_.phase(static_cast<int>(i)).Increment(delta);
    }
    last_phase_seconds_ = p.phase_seconds;
    if (o_.check_parameters) check_parameters(p.step);
    // The trainer writes a step's checkpoint before reporting the step.
    if (a_.rank() == 0 && config_.checkpoint_every_steps > 0 && p.step % config_.checkpoint_every_steps == 0 &&
        p.step < p.total_steps) {
      const std::string path = stages::checkpoint_path(a_.output_dir() + "/checkpoints", p.step);
      if (std::ifstream(path).good()) {
        // Queued in the session at once: it reaches the coordinator with the
        // next report or the completion, also after an outage or an abort.
        session_.queue_artifacts(a_.assignment_id(), {artifact(v1::ARTIFACT_KIND_CHECKPOINT, path, p.step, false)});
        registered_.insert(path);
      }
    }
    last_progress_ = p;
    if (stop_requested(o_)) throw Aborted("the worker is stopping");
    if (session_.aborted(a_.assignment_id())) throw Aborted("assignment aborted by the coordinator");
    flush_report(p, p.step == p.total_steps);
  }

  void flush_report(const stages::StepProgress& p, bool force) {
    const auto now = Clock::now();
    if (!force && now - last_report_ < o_.report_interval) return;
    last_report_ = now;
    v1::StageProgress progress;
    progress.set_stage(a_.stage());
    progress.set_generation(a_.generation());
    progress.set_epoch(static_cast<int>(p.epoch));
    progress.set_total_epochs(p.epochs);
    progress.set_step(p.step);
    progress.set_total_steps(p.total_steps);
    progress.set_loss(p.loss.total);
    progress.set_samples_per_second(p.samples_per_second * a_.world_size());
    progress.set_eta_seconds(p.step > 0 ? p.eta_seconds : -1);
    std::map<std::string, double> metrics{{"loss", p.loss.total},
                                          {"learning_rate", p.loss.learning_rate},
                                          {"grad_norm", p.loss.grad_norm},
                                          {"data_wait_seconds", last_wait_},
                                          {"allreduce_seconds", allreduce_total_},
                                          {"elapsed_seconds", p.elapsed_seconds}};
    for (const auto& part : p.loss.parts) metrics["loss_" + part.name] = part.value;
    const bool go_on = session_.report_progress(a_.assignment_id(), progress, metrics);
    if (!go_on && p.step < p.total_steps) throw Aborted("assignment aborted by the coordinator");
  }

  // Sums a small tensor (loss normalisers, BatchNorm moments) over the
  // group in place; Gloo reduces host tensors, NCCL device ones.
  void sum_over_group(at::Tensor& t) {
    const bool host_backend = group_->backend() == CollectiveBackend::kGloo;
    if (host_backend != t.device().is_cpu()) {
      at::Tensor moved = host_backend ? t.cpu().contiguous() : t.to(at::Device(at::kCUDA, static_cast<c10::DeviceIndex>(o_.cuda_device))).contiguous();
      group_->all_reduce_sum({moved});
      t.copy_(moved);
      return;
    }
    at::Tensor dense = t.contiguous();
    group_->all_reduce_sum({dense});
    if (!dense.is_same(t)) t.copy_(dense);
  }

  // Every rank's parameters must hash like rank 0's, after every step.
  void check_parameters(std::int64_t step) {
    const std::uint64_t mine = parameter_hash(params_);
    const at::Device device = params_.empty() ? at::Device(at::kCPU) : params_.front().device();
    at::Tensor reference = at::tensor({static_cast<std::int64_t>(mine)}, at::kLong).to(device);
    group_->broadcast({reference}, 0);
    const auto theirs = static_cast<std::uint64_t>(reference.cpu().item<std::int64_t>());
    at::Tensor mismatches = at::tensor({static_cast<std::int64_t>(mine != theirs)}, at::kLong).to(device);
    group_->all_reduce_sum({mismatches});
    const std::int64_t diverged = mismatches.cpu().item<std::int64_t>();
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(mine));
    hashes_ << "{\"step\": " << step << ", \"rank\": " << a_.rank() << ", \"hash\": \"" << hex << "\"}\n";
    hashes_.flush();
    if (diverged > 0)
      throw std::runtime_error("parameters diverged across ranks after step " + std::to_string(step) + " (" +
                               std::to_string(diverged) + " rank(s) differ from rank 0)");
  }

  WorkerSession& session_;
  const v1::Assignment& a_;
  const TrainerWorkerOptions& o_;
  TrainerMetrics& m_;
  const stages::ExperimentConfig& config_;
  ExperimentStage stage_;
  std::unique_ptr<ProcessGroup> group_;
  std::unique_ptr<StreamedSampleSource> samples_;
  std::unique_ptr<GradientBuckets> buckets_;
  std::vector<at::Tensor> params_;
  std::ofstream hashes_;
  std::set<std::string> registered_;  // checkpoints handed to the session for registration
  stages::StepProgress last_progress_;
  Clock::time_point last_step_;
  Clock::time_point last_report_{};
  double last_wait_ = 0;
  double allreduce_total_ = 0;
  model::PhaseSeconds last_phase_seconds_{};
  std::vector<double> step_durations_;  // wall time of each step of this run
};

AssignmentOutcome run_stage(WorkerSession& session, const v1::Assignment& a, const TrainerWorkerOptions& o,
                            TrainerMetrics& m, const stages::ExperimentConfig& config, ExperimentStage stage) {
  std::filesystem::create_directories(a.output_dir());
  AssignmentOutcome outcome;
  if (stage == ExperimentStage::kTargetMix || stage == ExperimentStage::kAdvMix)
    return TrainingRun(session, a, o, m, config, stage).run();
  if (a.rank() != 0) return outcome;  // one rank labels and evaluates
  const StageInputs inputs = stage_inputs(a);
  stages::ExperimentData data;
  try {
    data = stages::load_experiment_data(config, trainer_data_needs(config, stage, 0));
  } catch (const toda::data::DatasetError& e) {  // missing or unreadable data stays so on a retry
    throw PermanentFailure(std::string("the stage's data cannot be read: ") + e.what());
  }
  if (stage == ExperimentStage::kPseudoLabel) {
    if (inputs.teacher_checkpoint.empty())
      throw std::invalid_argument("pseudo_label: the assignment carries no stage-1 checkpoint");
    const std::string path = a.output_dir() + "/pseudo_labels.todapl";
    const auto summary = stages::run_pseudo_label_stage(config, data, inputs.teacher_checkpoint, path);
    spdlog::info("trainer: {} pseudo-boxes on {} scans (mean score {:.3f})", summary.boxes, summary.frames,
                 summary.mean_score);
    outcome.artifacts.push_back(artifact(v1::ARTIFACT_KIND_PSEUDO_LABELS, path, 0, true));
    outcome.profile = profile_message(stages::pseudo_label_profile(summary, config.device));
  } else {
    const std::string checkpoint = inputs.evaluated_checkpoint();
    if (checkpoint.empty()) throw std::invalid_argument("evaluate: the assignment carries no trained checkpoint");
    const std::string metrics_path = a.output_dir() + "/metrics.json";
    const auto evaluation = stages::run_evaluation_stage(config, data, checkpoint, metrics_path);
    spdlog::info("trainer: {} on {} frames: mAP {:.4f} NDS {:.4f}", checkpoint, evaluation.num_frames,
                 evaluation.mean_ap, evaluation.nd_score);
    outcome.artifacts.push_back(artifact(v1::ARTIFACT_KIND_RESULTS, metrics_path, 0, true));
    outcome.rows = result_rows(config, evaluation);
  }
  return outcome;
}

void run_assignment(WorkerSession& session, const v1::Assignment& a, const TrainerWorkerOptions& o,
                    TrainerMetrics& m) {
  spdlog::info("trainer: assignment {} (rank {} of {})", a.assignment_id(), a.rank(), a.world_size());
  const auto start = Clock::now();
  stages::ExperimentConfig config;
  ExperimentStage stage = ExperimentStage::kTargetMix;
  try {  // a config the stage logic rejects fails the experiment at once: a retry would read it the same way
    config = assignment_config(a, o.config_root);
    stage = experiment_stage(a.stage());
  } catch (const std::exception& e) {
    spdlog::error("trainer: {} failed: {}", a.assignment_id(), e.what());
    session.complete(a.assignment_id(), false, e.what(), false);
    return;
  }
  try {
    if (config.device == "cuda") config.device = "cuda:" + std::to_string(o.cuda_device);
    const AssignmentOutcome outcome = run_stage(session, a, o, m, config, stage);
    const bool accepted = session.complete(a.assignment_id(), true, "", true, outcome.artifacts, outcome.rows,
                                           outcome.profile ? &*outcome.profile : nullptr);
    spdlog::info("trainer: {} done in {:.1f} s{}", a.assignment_id(),
                 std::chrono::duration<double>(Clock::now() - start).count(), accepted ? "" : " (not accepted)");
  } catch (const Aborted& e) {
    spdlog::warn("trainer: {} stopped: {}", a.assignment_id(), e.what());
    session.complete(a.assignment_id(), false, e.what(), true);
  } catch (const std::exception& e) {
    if (assignment_stopped(session, a, o)) {  // e.g. the cancelled sample stream
      spdlog::warn("trainer: {} stopped: {}", a.assignment_id(), e.what());
      session.complete(a.assignment_id(), false, e.what(), true);
      return;
    }
    // A bad config, a NaN loss, unreadable data, a full disk: a retry would
    // fail the same way (failure_class.h).
    const bool retryable = retryable_failure(e);
    if (retryable && peer_symptom(e)) {
      // Another rank failed first, most likely: let its root cause reach
      // the coordinator before this symptom does.
      const auto until = Clock::now() + kPeerSymptomDelay;
      while (Clock::now() < until && !assignment_stopped(session, a, o))
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    spdlog::error("trainer: {} failed ({}): {}", a.assignment_id(), retryable ? "retryable" : "permanent", e.what());
    session.complete(a.assignment_id(), false, e.what(), retryable);
  }
}

}  // namespace

std::uint64_t parameter_hash(const std::vector<at::Tensor>& tensors) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const auto& t : tensors) {
    const at::Tensor c = t.detach().cpu().contiguous();
    const auto* bytes = static_cast<const unsigned char*>(c.data_ptr());
    const std::size_t n = static_cast<std::size_t>(c.numel()) * c.element_size();
    for (std::size_t i = 0; i < n; ++i) {
      h ^= bytes[i];
      h *= 1099511628211ULL;
    }
  }
  return h;
}

int run_trainer_worker(const TrainerWorkerOptions& o) {
  TrainerMetrics metrics;
  WorkerRegistration registration;
  registration.role = v1::WORKER_ROLE_TRAINER;
  registration.host = o.host;
  registration.resources.set_gpus(torch::cuda::is_available() ? 1 : 0);
  registration.resources.set_cpus(static_cast<int>(std::thread::hardware_concurrency()));
  if (o.metrics_port >= 0) {
    try {
      const std::string token = o.metrics_token_file.empty() ? "" : server::read_metrics_token(o.metrics_token_file);
      const int port = metrics.exported.expose(o.metrics_host, o.metrics_port, token);
      registration.metrics_address = metrics_address(o.metrics_host, o.host, port);
    } catch (const std::exception& e) {
      spdlog::error("trainer: {}", e.what());
      return 1;
    }
    spdlog::info("trainer: metrics on http://{}/metrics{}", registration.metrics_address,
                 o.metrics_token_file.empty() ? "" : " (bearer token required)");
  }
  std::unique_ptr<WorkerSession> session;
  try {
    session = std::make_unique<WorkerSession>(o.coordinator, registration);
  } catch (const std::exception& e) {
    spdlog::error("trainer: {}", e.what());
    return 1;
  }
  {
    LogShipper logs(*session);  // the assignments' log lines, for `toda logs`
    // A wedged group (an interrupted collective) ends the loop: see below.
    serve_assignments(*session, "trainer", [&] { return stop_requested(o) || process_has_wedged_group(); },
                      o.max_assignments,
                      [&](const v1::Assignment& assignment) {
                        metrics.bind(assignment.experiment_id(), assignment.stage(), assignment.rank());
                        logs.set_assignment(assignment.assignment_id());
                        run_assignment(*session, assignment, o, metrics);
                        logs.set_assignment("");
                      });
  }
  session->stop();
  if (process_has_wedged_group()) {
    // A Gloo thread is still blocked on a stopped peer and holds this rank's
    // sockets (and, on rank 0, the store's port) until the collective
    // timeout; only a fresh process is sure to rendezvous again. The
    // supervisor (`toda up`, Kubernetes, Slurm) starts one.
    spdlog::error("trainer: a collective was interrupted and its group is wedged; exiting with {} so that this "
                  "worker is started afresh",
                  kExitWedgedGroup);
    spdlog::default_logger()->flush();
    std::_Exit(kExitWedgedGroup);
  }
  return 0;
}

}  // namespace toda::worker
