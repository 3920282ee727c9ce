#include "client/up_command.h"

#include <signal.h>
#include <spdlog/spdlog.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <optional>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "client/certificate_authority.h"
#include "client/child_process.h"
#include "client/cluster_credentials.h"
#include "client/coordinator_client.h"
#include "client/stage_profile_table.h"
#include "proto/transport_security.h"
#include "server/coordinator_server.h"

namespace toda::client {

namespace {

using Clock = std::chrono::steady_clock;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

std::string absolute(const std::string& path) {
  if (path.empty() || path.front() == '/') return path;
  char cwd[4096];
  if (!::getcwd(cwd, sizeof cwd)) return path;
  return std::string(cwd) + "/" + path;
}

std::string parent_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? "." : path.substr(0, slash);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Worker {
  std::string name;
  std::vector<std::string> argv;  // to start it again after a crash
  std::unique_ptr<ChildProcess> process;
  int metrics_port = -1;
  int restarts = 0;
  bool ended = false;
};

// The principals of `toda up`'s certificates: the CLI's admin and the workers.
constexpr const char* kUpPrincipals =
    "# toda up: the certificates in this folder and their roles\n"
    "principals:\n"
    "  - {name: admin, roles: [admin], certificate: admin}\n"
    "  - {name: worker, roles: [worker], certificate: worker}\n";

bool final_state(v1::ExperimentState s) {
  return s == v1::EXPERIMENT_STATE_SUCCEEDED || s == v1::EXPERIMENT_STATE_FAILED ||
         s == v1::EXPERIMENT_STATE_CANCELLED;
}

// Stops every worker: SIGTERM, wait up to `grace`, then SIGKILL; all reaped.
void stop_workers(std::vector<Worker>& workers, std::chrono::seconds grace) {
  for (auto& w : workers)
    if (!w.ended) ::kill(w.process->pid(), SIGTERM);
  const auto deadline = Clock::now() + grace;
  for (auto& w : workers) {
    if (w.ended) continue;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    auto code = w.process->wait_for(std::max(left, std::chrono::milliseconds(0)));
    if (!code) {
      spdlog::warn("up: {} did not stop within {} s; killing it", w.name, grace.count());
      w.process->kill();
      code = w.process->wait_for(std::chrono::seconds(5));
    }
    w.ended = true;
    spdlog::info("up: {} exited ({})", w.name, code ? std::to_string(*code) : std::string("unknown"));
  }
}

}  // namespace

int run_up(const UpOptions& o) {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  std::string dir = o.dir;
  bool temporary = false;
  if (dir.empty()) {
    std::string pattern = "/tmp/toda-up-XXXXXX";
    if (!::mkdtemp(pattern.data())) throw std::runtime_error("up: cannot make a temporary folder");
    dir = pattern;
    temporary = true;
  } else {
    ::mkdir(dir.c_str(), 0755);
  }
  dir = absolute(dir);

  std::optional<ClusterCredentials> credentials;
  if (!o.insecure) {
    credentials = make_cluster_credentials(dir + "/certs", {"coordinator", "worker", "admin"});
    write_private_file(dir + "/certs/principals.yaml", kUpPrincipals, 0644);
  }

  server::CoordinatorServerOptions co;
  co.listen = "127.0.0.1:" + std::to_string(o.port);
  if (credentials) {
    co.security = credentials->security_of("coordinator");
    co.principals_file = dir + "/certs/principals.yaml";
    // This process's own client calls (submit, watch) are the admin's.
    rpc::set_process_security(credentials->security_of("admin"));
  }
  co.coordinator.db_path = dir + "/coordinator.db";
  co.coordinator.artifact_root = dir + "/artifacts";
  co.coordinator.heartbeat_interval = std::chrono::milliseconds(1000);
  co.coordinator.missed_heartbeats = 10;
  co.metrics_port = o.metrics_port;
  co.max_message_bytes = 16 << 20;
  for (const auto& root : o.data_roots) co.coordinator.paths.data_roots.push_back(absolute(root));
  co.coordinator.paths.config_root = absolute(o.submit.empty() ? o.config_root : parent_of(absolute(o.submit)));
  co.coordinator.paths.artifact_root = co.coordinator.artifact_root;
  server::CoordinatorServer coordinator(co);
  std::cout << "coordinator  " << coordinator.target() << "  metrics "
            << (coordinator.metrics_port() >= 0 ? "http://127.0.0.1:" + std::to_string(coordinator.metrics_port()) + "/metrics"
                                                : std::string("off"))
            << "  (state in " << dir << ")" << std::endl;
  if (credentials) {
    std::cout << "client  TODA_TLS_CA=" << credentials->ca() << " TODA_TLS_CERT=" << credentials->cert("admin")
              << " TODA_TLS_KEY=" << credentials->key("admin") << std::endl;
  }

  const std::string exe = o.toda_binary.empty() ? self_executable() : o.toda_binary;
  const std::string config_root = absolute(o.submit.empty() ? o.config_root : parent_of(absolute(o.submit)));
  std::vector<Worker> workers;
  const auto metrics_port = [&](int offset) { return o.metrics_port < 0 ? -1 : o.metrics_port + offset; };
  const auto add_security = [&](std::vector<std::string>& argv) {
    if (!credentials) {
      argv.push_back("--insecure");
      return;
    }
    const auto flags = credentials->flags_of("worker");
    argv.insert(argv.end(), flags.begin(), flags.end());
  };
  for (int i = 0; i < o.augmenters; ++i) {
    Worker w;
    w.name = "augmenter " + std::to_string(i);
    w.metrics_port = metrics_port(1 + i);
    std::vector<std::string> argv{exe,           "worker",      "augmenter",
                                  "--coordinator", coordinator.target(), "--config-root",
                                  config_root,   "--threads",   std::to_string(o.augmenter_threads)};
    if (w.metrics_port >= 0) argv.insert(argv.end(), {"--metrics-port", std::to_string(w.metrics_port)});
    add_security(argv);
    // Only the workers' certificate may stream batches.
    if (credentials) argv.insert(argv.end(), {"--principals", dir + "/certs/principals.yaml"});
    w.argv = argv;
    w.process = std::make_unique<ChildProcess>(argv);
    workers.push_back(std::move(w));
  }
  for (int i = 0; i < o.trainers; ++i) {
    Worker w;
    w.name = "trainer " + std::to_string(i);
    w.metrics_port = metrics_port(1 + o.augmenters + i);
    std::vector<std::string> argv{exe, "worker", "trainer", "--coordinator", coordinator.target(), "--config-root",
                                  config_root};
    if (w.metrics_port >= 0) argv.insert(argv.end(), {"--metrics-port", std::to_string(w.metrics_port)});
    if (o.check_parameters) argv.push_back("--check-parameters");
    argv.insert(argv.end(), {"--cuda-device", std::to_string(i)});  // one GPU per trainer (configs with device: cuda)
    add_security(argv);
    w.argv = argv;
    w.process = std::make_unique<ChildProcess>(argv);
    workers.push_back(std::move(w));
  }
  for (const auto& w : workers)
    std::cout << w.name << "  pid " << w.process->pid() << "  metrics "
              << (w.metrics_port >= 0 ? "http://127.0.0.1:" + std::to_string(w.metrics_port) + "/metrics"
                                      : std::string("off"))
              << std::endl;

  int exit_code = 0;
  std::string experiment;
  std::thread watcher;  // follows the experiment's events (joined after the coordinator stops at the latest)
  try {
    CoordinatorClientOptions cc;
    cc.target = coordinator.target();
    CoordinatorClient client(cc);
    if (!o.submit.empty()) {
      v1::SubmitExperimentRequest request;
      request.set_config_yaml(read_text(o.submit));
      for (const auto& s : o.overrides) request.add_overrides(s);
      experiment = client.submit(request).experiment().id();
      std::cout << "submitted " << o.submit << " as " << experiment << std::endl;
    }
    // The watch stream prints every state change and progress report (a
    // poll would miss a stage shorter than its period); the loop below only
    // watches the processes, the deadline and the final state.
    if (!experiment.empty()) {
      watcher = std::thread([cc, experiment] {
        try {
          CoordinatorClient watch_client(cc);
          watch_client.watch(experiment, [&](const v1::ExperimentEvent& ev) {
            std::ostringstream line;
            if (ev.has_snapshot()) {
              line << experiment << " " << v1::ExperimentState_Name(ev.snapshot().state());
            } else if (ev.has_state_change()) {
              line << experiment << " " << v1::ExperimentState_Name(ev.state_change().to_state());
            } else if (ev.has_progress()) {
              line << experiment << " " << v1::Stage_Name(ev.progress().stage()) << " step " << ev.progress().step()
                   << "/" << ev.progress().total_steps() << " loss " << ev.progress().loss();
            } else {
              return;
            }
            std::cout << line.str() << std::endl;
          });
        } catch (const std::exception& e) {
          spdlog::warn("up: the watch of {} ended: {}", experiment, e.what());
        }
      });
    }
    const auto join_watcher = [&watcher] {
      if (watcher.joinable()) watcher.join();
    };
    const auto started = Clock::now();
    while (!g_stop.load()) {
      for (auto& w : workers) {
        if (w.ended) continue;
        if (const auto code = w.process->wait_for(std::chrono::milliseconds(0))) {
          if (w.restarts < o.max_restarts && !g_stop.load()) {
            ++w.restarts;
            w.process = std::make_unique<ChildProcess>(w.argv);
            spdlog::warn("up: {} exited on its own with status {}; started it again (restart {}/{}), pid {}", w.name,
                         *code, w.restarts, o.max_restarts, w.process->pid());
            std::cout << w.name << "  restarted  pid " << w.process->pid() << std::endl;
            continue;
          }
          w.ended = true;
          spdlog::error("up: {} exited on its own with status {}{}; stopping the cluster", w.name, *code,
                        o.max_restarts > 0 ? " after " + std::to_string(w.restarts) + " restart(s)" : "");
          exit_code = 1;
        }
      }
      if (exit_code != 0) break;
      if (!experiment.empty()) {
        const v1::Experiment e = client.get(experiment);
        if (final_state(e.state())) {
          join_watcher();  // the stream ends with the final state change
          if (e.state() != v1::EXPERIMENT_STATE_SUCCEEDED) {
            std::cout << "error: " << e.error() << std::endl;
            exit_code = 1;
          } else {
            const v1::GetResultsResponse results = client.results(experiment);
            for (const auto& row : results.rows())
              std::cout << "result  " << row.run() << "  " << row.split() << "  " << row.object_class() << "  AP "
                        << row.ap() << "  NDS " << (row.has_nds() ? row.nds() : 0.0) << std::endl;
            // What `toda results --profile` would print, before the coordinator goes.
            std::cout << "stage profiles of " << experiment << ":\n"
                      << format_stage_profiles({results.profiles().begin(), results.profiles().end()}) << std::flush;
          }
          break;
        }
        if (o.timeout_s > 0 && Clock::now() - started > std::chrono::seconds(o.timeout_s)) {
          spdlog::error("up: {} not final after {} s", experiment, o.timeout_s);
          exit_code = 1;
          break;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
  } catch (const std::exception& e) {
    spdlog::error("up: {}", e.what());
    exit_code = 1;
  }
  if (g_stop.load()) spdlog::info("up: stopping (signal)");
  stop_workers(workers, std::chrono::seconds(o.grace_s));
  coordinator.shutdown();  // ends a watch stream that is still open
  if (watcher.joinable()) watcher.join();
  if (temporary) {
    const std::string command = "rm -rf '" + dir + "'";
    if (std::system(command.c_str()) != 0) spdlog::warn("up: could not remove {}", dir);
  }
  return exit_code;
}

void add_up_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<UpOptions>();
  auto* cmd = app.add_subcommand("up", "Run a local cluster: coordinator, trainers and augmenters (Ctrl-C stops it)");
  cmd->add_option("--trainers", o->trainers, "Trainer worker processes")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--augmenters", o->augmenters, "Augmentation worker processes")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  cmd->add_option("--augmenter-threads", o->augmenter_threads, "Threads building each batch in every augmenter")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--dir", o->dir, "Folder for the coordinator's database and the artifacts (default: temporary)");
  cmd->add_option("--port", o->port, "Coordinator gRPC port (0: any free port)")->check(CLI::Range(0, 65535));
  cmd->add_option("--metrics-port", o->metrics_port, "First /metrics port (-1: none)")
      ->check(CLI::Range(-1, 65000))
      ->capture_default_str();
  cmd->add_option("--config-root", o->config_root, "Folder experiment configs' relative paths resolve in")
      ->capture_default_str();
  cmd->add_flag("--check-parameters", o->check_parameters, "Trainers compare parameter hashes after every step");
  cmd->add_option("--restarts", o->max_restarts, "Times a worker that exits on its own is started again (0: stop)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  cmd->add_option("--submit", o->submit, "Experiment YAML to submit and follow to its end");
  cmd->add_option("--set", o->overrides, "Override a config key of --submit: dotted.key=value (repeatable)");
  cmd->add_option("--timeout", o->timeout_s, "With --submit: seconds before giving up (0: never)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--insecure", o->insecure, "Plaintext on loopback, no certificates and no principals");
  cmd->add_option("--data-root", o->data_roots, "Confine experiment config paths to these folders (repeatable)");
  cmd->callback([o, &exit_code] {
    try {
      exit_code = run_up(*o);
    } catch (const std::exception& e) {
      spdlog::error("up: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
