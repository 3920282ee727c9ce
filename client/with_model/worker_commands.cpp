#include "client/with_model/worker_commands.h"

#include <signal.h>

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <thread>

#include "client/coordinator_client.h"
#include "client/security_flags.h"
#include "worker/augment_worker.h"
#include "worker/trainer_worker.h"

namespace toda::client {

namespace {

std::atomic<bool> g_stop{false};

void on_signal(int) { g_stop.store(true); }

// SIGINT/SIGTERM end a worker within `grace`: a clean stop (the current
// assignment fails, the worker deregisters) when it gets there in time, an
// exit with status 3 when something (a rendezvous, a collective) still
// blocks then; the coordinator's lease expiry does the rest.
void exit_after_stop_grace(std::chrono::seconds grace) {
  std::thread([grace] {
    while (!g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::this_thread::sleep_for(grace);
    spdlog::error("worker: still busy {} s after the stop request; exiting now", grace.count());
    spdlog::default_logger()->flush();
    std::_Exit(3);
  }).detach();
}

// Makes the flags the process's TLS and token; false (exit code 1, the
// error printed) when a file cannot be read.
bool apply_flags(const SecurityFlags& flags, const char* worker, int& exit_code) {
  try {
    apply_security_flags(flags);
    return true;
  } catch (const std::exception& e) {
    std::cerr << "toda worker " << worker << ": " << e.what() << "\n";
    exit_code = 1;
    return false;
  }
}

void stop_on_signals() {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

}  // namespace

void add_worker_commands(CLI::App& app, int& exit_code) {
  auto* worker = app.add_subcommand("worker", "Run a trainer or augmentation worker of the service");
  worker->require_subcommand(1);

  auto security = std::make_shared<SecurityFlags>();
  auto trainer = std::make_shared<worker::TrainerWorkerOptions>();
  trainer->coordinator = default_coordinator_address();
  auto bucket_mb = std::make_shared<double>(25.0);
  auto* t = worker->add_subcommand("trainer", "Train data-parallel ranks of the coordinator's stages");
  t->add_option("--coordinator", trainer->coordinator, "Coordinator address host:port (default $TODA_COORDINATOR)");
  t->add_option("--host", trainer->host, "Address other workers reach this one by");
  t->add_option("--metrics-port", trainer->metrics_port, "Serve /metrics on this port (0: any free port)")
      ->check(CLI::Range(0, 65535));
  t->add_option("--metrics-host", trainer->metrics_host, "Address /metrics binds (0.0.0.0: every interface)")
      ->capture_default_str();
  t->add_option("--metrics-token-file", trainer->metrics_token_file,
                "Require this file's bearer token of every /metrics scrape");
  t->add_option("--config-root", trainer->config_root, "Folder the experiment configs' relative paths resolve in");
  t->add_option("--cuda-device", trainer->cuda_device, "GPU index for configs with device: cuda")
      ->check(CLI::Range(0, 63));
  t->add_flag("--check-parameters", trainer->check_parameters,
              "Compare every rank's parameter hash with rank 0's after every step");
  t->add_option("--bucket-mb", *bucket_mb, "Gradient bucket size in MiB")->check(CLI::Range(0.001, 4096.0));
  t->add_option("--max-assignments", trainer->max_assignments, "Exit after this many assignments (0: never)")
      ->check(CLI::NonNegativeNumber);
  auto collective_timeout_s = std::make_shared<int>(120);
  t->add_option("--collective-timeout-s", *collective_timeout_s,
                "Rendezvous and collective timeout of a stage group, seconds")
      ->check(CLI::Range(1, 86400))
      ->capture_default_str();
  auto trainer_grace_s = std::make_shared<int>(30);
  t->add_option("--stop-grace-s", *trainer_grace_s, "After SIGTERM/SIGINT, exit at the latest this much later")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  add_security_flags(t, *security);
  t->callback([trainer, bucket_mb, collective_timeout_s, trainer_grace_s, security, &exit_code] {
    stop_on_signals();
    if (!apply_flags(*security, "trainer", exit_code)) return;
    exit_after_stop_grace(std::chrono::seconds(*trainer_grace_s));
    trainer->collective_timeout = std::chrono::seconds(*collective_timeout_s);
    trainer->stop = &g_stop;
    trainer->buckets.bucket_bytes = static_cast<std::int64_t>(*bucket_mb * (1 << 20));
    exit_code = worker::run_trainer_worker(*trainer);
  });

  auto augmenter = std::make_shared<worker::AugmentWorkerOptions>();
  augmenter->coordinator = default_coordinator_address();
  auto* a = worker->add_subcommand("augmenter", "Stream augmented training samples to the trainers (CPU only)");
  a->add_option("--coordinator", augmenter->coordinator, "Coordinator address host:port (default $TODA_COORDINATOR)");
  a->add_option("--host", augmenter->host, "Address trainers reach this worker by");
  a->add_option("--data-port", augmenter->data_port, "Port of the data plane (0: any free port)")
      ->check(CLI::Range(0, 65535));
  a->add_option("--metrics-port", augmenter->metrics_port, "Serve /metrics on this port (0: any free port)")
      ->check(CLI::Range(0, 65535));
  a->add_option("--metrics-host", augmenter->metrics_host, "Address /metrics binds (0.0.0.0: every interface)")
      ->capture_default_str();
  a->add_option("--metrics-token-file", augmenter->metrics_token_file,
                "Require this file's bearer token of every /metrics scrape");
  a->add_option("--principals", augmenter->principals_file,
                "The coordinator's principals file: stream only to principals with the worker role");
  a->add_option("--config-root", augmenter->config_root, "Folder the experiment configs' relative paths resolve in");
  a->add_option("--threads", augmenter->threads, "Threads building each batch")->check(CLI::Range(1, 256));
  a->add_option("--max-assignments", augmenter->max_assignments, "Exit after this many assignments (0: never)")
      ->check(CLI::NonNegativeNumber);
  auto augmenter_grace_s = std::make_shared<int>(30);
  a->add_option("--stop-grace-s", *augmenter_grace_s, "After SIGTERM/SIGINT, exit at the latest this much later")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  add_security_flags(a, *security);
  a->callback([augmenter, augmenter_grace_s, security, &exit_code] {
    stop_on_signals();
    if (!apply_flags(*security, "augmenter", exit_code)) return;
    exit_after_stop_grace(std::chrono::seconds(*augmenter_grace_s));
    augmenter->stop = &g_stop;
    exit_code = worker::run_augment_worker(*augmenter);
  });
}

}  // namespace toda::client
