#include "worker/augment_worker.h"

#include <spdlog/spdlog.h>

#include <memory>
#include <stdexcept>
#include <thread>

#include "augment/data/dataset.h"
#include "proto/rpc_host.h"
#include "server/access_control.h"
#include "server/metrics_endpoint.h"
#include "server/scheduler.h"
#include "worker/augmenter_data_plane.h"
#include "worker/contract_batch_source.h"
#include "worker/failure_class.h"
#include "worker/service_stage.h"
#include "worker/stages/experiment_runner.h"
#include "worker/log_shipper.h"
#include "worker/worker_metrics.h"
#include "worker/worker_session.h"

namespace toda::worker {

namespace {

using Clock = std::chrono::steady_clock;
using stages::ExperimentStage;

bool stop_requested(const AugmentWorkerOptions& o) { return o.stop && o.stop->load(); }

// This augmenter's share of each trainer rank it serves: its position among
// that rank's augmenters, in the coordinator's pairing order.
std::vector<ServedStage::Share> shares_of(const v1::Assignment& a) {
  const auto pairs = server::augmenter_pairs(a.world_size(), a.augmenters());
  std::vector<ServedStage::Share> shares;
  for (int rank : a.trainer_ranks()) {
    ServedStage::Share s;
    s.rank = rank;
    s.augmenters = 0;
    s.k = -1;
    for (const auto& [r, aug] : pairs) {
      if (r != rank) continue;
      if (aug == a.rank()) s.k = s.augmenters;
      ++s.augmenters;
    }
    if (s.k < 0)
      throw std::invalid_argument("augmenter " + std::to_string(a.rank()) + " is not paired with trainer rank " +
                                  std::to_string(rank));
    shares.push_back(s);
  }
  return shares;
}

// Streams one training stage; returns when the share was sent or on abort.
void serve_stage(WorkerSession& session, const v1::Assignment& a, const AugmentWorkerOptions& o,
                 AugmenterDataPlane& plane, AugmenterMetrics& metrics, const stages::ExperimentConfig& config,
                 ExperimentStage stage) {
  const auto start = Clock::now();
  const StageInputs inputs = stage_inputs(a);
  stages::ExperimentData data;
  try {
    data = stages::load_experiment_data(config, augmenter_data_needs(config, stage));
  } catch (const toda::data::DatasetError& e) {  // missing or unreadable data stays so on a retry
    throw PermanentFailure(std::string("the stage's data cannot be read: ") + e.what());
  }
  const auto source = stage_sample_source(config, data, stage, inputs);
  const stages::StageTraining& training = stage_training(config, stage);
  ContractBatchOptions co;
  co.stage = static_cast<int>(a.stage());
  co.global_batch = stages::fitted_global_batch(training.batch_size, source->size(), a.world_size());
  co.seed = config.seed;
  co.epochs = training.epochs;
  co.two_views = stage_has_two_views(config, stage);
  co.threads = o.threads;
  auto batches = std::make_shared<ContractBatchSource>(source, co);
  ServedStage served;
  served.experiment_id = a.experiment_id();
  served.world_size = a.world_size();
  served.ranks = shares_of(a);
  served.block_steps = kStreamBlockSteps;
  served.start_step = a.start_step();
  served.source = batches;
  plane.serve(served);
  spdlog::info("augmenter: serving {} ({} samples, {} steps, batch {}) to {} rank(s), ready after {:.1f} s",
               a.assignment_id(), source->size(), batches->total_steps(), co.global_batch, served.ranks.size(),
               std::chrono::duration<double>(Clock::now() - start).count());

  auto last_report = Clock::now();
  while (!plane.sent_all()) {
    if (stop_requested(o)) {
      plane.clear();
      throw std::runtime_error("the worker is stopping");
    }
    if (session.aborted(a.assignment_id())) {
      plane.clear();
      throw std::runtime_error("assignment aborted by the coordinator");
    }
    if (Clock::now() - last_report > o.report_interval) {
      last_report = Clock::now();
      v1::StageProgress progress;
      progress.set_stage(a.stage());
      progress.set_generation(a.generation());
      progress.set_eta_seconds(-1);
      session.report_progress(a.assignment_id(), progress,
                              {{"batches_total", metrics.batches->Value()},
                               {"stream_bytes_total", metrics.stream_bytes->Value()},
                               {"augment_seconds", batches->augment_seconds()}});
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  plane.clear();
  spdlog::info("augmenter: {} streamed ({:.0f} batches, {:.1f} MB in all, {:.1f} s augmenting)", a.assignment_id(),
               metrics.batches->Value(), metrics.stream_bytes->Value() / 1e6, batches->augment_seconds());
}

void run_assignment(WorkerSession& session, const v1::Assignment& a, const AugmentWorkerOptions& o,
                    AugmenterDataPlane& plane, AugmenterMetrics& metrics) {
  spdlog::info("augmenter: assignment {} (augmenter {} of {}, ranks {})", a.assignment_id(), a.rank(), a.augmenters(),
               a.trainer_ranks_size());
  stages::ExperimentConfig config;
  ExperimentStage stage = ExperimentStage::kTargetMix;
  try {  // a config the stage logic rejects fails the experiment at once
    config = assignment_config(a, o.config_root);
    stage = experiment_stage(a.stage());
  } catch (const std::exception& e) {
    spdlog::error("augmenter: {} failed: {}", a.assignment_id(), e.what());
    session.complete(a.assignment_id(), false, e.what(), false);
    return;
  }
  try {
    const bool trains = stage == ExperimentStage::kTargetMix || stage == ExperimentStage::kAdvMix;
    if (trains && a.trainer_ranks_size() > 0) serve_stage(session, a, o, plane, metrics, config, stage);
    session.complete(a.assignment_id(), true, "", true);
  } catch (const std::exception& e) {
    plane.clear();
    const bool retryable = retryable_failure(e);  // failure_class.h
    spdlog::error("augmenter: {} failed ({}): {}", a.assignment_id(), retryable ? "retryable" : "permanent", e.what());
    session.complete(a.assignment_id(), false, e.what(), retryable);
  }
}

}  // namespace

int run_augment_worker(const AugmentWorkerOptions& o) {
  AugmenterMetrics metrics;
  std::shared_ptr<const server::AccessPolicy> access;
  try {
    if (!o.principals_file.empty())
      access = std::make_shared<server::AccessPolicy>(server::AccessPolicy{server::PrincipalDirectory::load(o.principals_file)});
  } catch (const std::exception& e) {
    spdlog::error("augmenter: {}", e.what());
    return 1;
  }
  AugmenterDataPlane plane(&metrics, o.max_chunk_bytes, o.build_ahead, access);
  rpc::RpcHostOptions host_options;
  host_options.address = o.host + ":" + std::to_string(o.data_port);
  host_options.health_service_names = {"toda.v1.DataPlane"};
  // With the cluster CA, only its members (a certificate it signed) may open
  // a stream: batches are training data.
  if (host_options.security.tls_server() && host_options.security.tls_client()) {
    host_options.client_certificates = rpc::ClientCertificates::kRequired;
    if (!access)
      spdlog::warn("augmenter: any certificate the cluster CA signed may stream batches; give --principals "
                   "(the coordinator's file) to serve only worker principals");
  }
  std::unique_ptr<rpc::RpcHost> host;
  WorkerRegistration registration;
  registration.role = v1::WORKER_ROLE_AUGMENTER;
  registration.host = o.host;
  registration.resources.set_cpus(static_cast<int>(std::thread::hardware_concurrency()));
  std::unique_ptr<WorkerSession> session;
  try {
    host = std::make_unique<rpc::RpcHost>(host_options, std::vector<grpc::Service*>{&plane});
    registration.data_address = host->target();
    if (o.metrics_port >= 0) {
      const std::string token = o.metrics_token_file.empty() ? "" : server::read_metrics_token(o.metrics_token_file);
      const int port = metrics.exported.expose(o.metrics_host, o.metrics_port, token);
      registration.metrics_address = metrics_address(o.metrics_host, o.host, port);
      spdlog::info("augmenter: metrics on http://{}/metrics{}", registration.metrics_address,
                   o.metrics_token_file.empty() ? "" : " (bearer token required)");
    }
    spdlog::info("augmenter: data plane on {}", registration.data_address);
    session = std::make_unique<WorkerSession>(o.coordinator, registration);
  } catch (const std::exception& e) {
    spdlog::error("augmenter: {}", e.what());
    return 1;
  }
  {
    LogShipper logs(*session);  // the assignments' log lines, for `toda logs`
    serve_assignments(*session, "augmenter", [&] { return stop_requested(o); }, o.max_assignments,
                      [&](const v1::Assignment& assignment) {
                        metrics.bind(assignment.experiment_id(), assignment.stage(), assignment.rank());
                        logs.set_assignment(assignment.assignment_id());
                        run_assignment(*session, assignment, o, plane, metrics);
                        logs.set_assignment("");
                      });
  }
  session->stop();
  host->shutdown();
  return 0;
}

}  // namespace toda::worker
