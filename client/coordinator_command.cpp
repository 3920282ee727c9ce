#include "client/coordinator_command.h"

#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>

#include "server/coordinator_server.h"

namespace toda::client {

void add_coordinator_options(CLI::App* cmd, CoordinatorCommandOptions& o) {
  cmd->add_option("--listen", o.listen, "gRPC address host:port (port 0 picks one)")->capture_default_str();
  cmd->add_option("--db", o.db, "SQLite database file (created if missing)")->capture_default_str();
  cmd->add_option("--artifacts", o.artifacts, "Artifact root: a local or shared-filesystem directory")
      ->capture_default_str();
  cmd->add_option("--metrics-port", o.metrics_port, "Prometheus /metrics port (-1: off, 0: pick one)")
      ->check(CLI::Range(-1, 65535))
      ->capture_default_str();
  cmd->add_option("--heartbeat-ms", o.heartbeat_ms, "Worker heartbeat interval")
      ->check(CLI::Range(std::int64_t{5}, std::int64_t{600000}))
      ->capture_default_str();
  cmd->add_option("--missed-heartbeats", o.missed_heartbeats, "Missed intervals before a worker is LOST")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--restart-grace-ms", o.restart_grace_ms,
                  "Extra lease after a restart, for workers still reconnecting")
      ->check(CLI::Range(std::int64_t{0}, std::int64_t{3600000}))
      ->capture_default_str();
  cmd->add_flag("--no-backfill", o.no_backfill, "Strict first-come-first-served scheduling");
  cmd->add_option("--metrics-host", o.metrics_host, "Address /metrics binds (default: the --listen host)");
  cmd->add_option("--metrics-token-file", o.metrics_token_file,
                  "File whose first line is the bearer token every /metrics scrape must send")
      ->check(CLI::ExistingFile);
  cmd->add_option("--principals", o.principals, "Principals file: callers, their tokens or certificates, roles")
      ->envname("TODA_PRINCIPALS");
  cmd->add_option("--data-root", o.data_roots,
                  "Folder experiment configs may read datasets from (repeatable; given: every config path must "
                  "lie in a data root, --config-root or --artifacts)");
  cmd->add_option("--config-root", o.config_root, "The workers' --config-root: where configs' relative paths resolve");
  cmd->add_option("--max-watches", o.max_watches, "Open watch streams per caller (0: no cap)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  add_security_flags(cmd, o.security);
}

int run_coordinator(const CoordinatorCommandOptions& o) {
  server::CoordinatorServerOptions options;
  options.listen = o.listen;
  options.coordinator.db_path = o.db;
  options.coordinator.artifact_root = o.artifacts;
  options.coordinator.heartbeat_interval = std::chrono::milliseconds(o.heartbeat_ms);
  options.coordinator.missed_heartbeats = o.missed_heartbeats;
  options.coordinator.restart_grace = std::chrono::milliseconds(o.restart_grace_ms);
  options.coordinator.scheduler.backfill = !o.no_backfill;
  options.metrics_port = o.metrics_port;
  options.metrics_host = o.metrics_host;
  options.metrics_token_file = o.metrics_token_file;
  options.security = transport_security(o.security);
  options.principals_file = o.principals;
  options.max_watches_per_caller = o.max_watches;
  const auto absolute = [](const std::string& p) { return std::filesystem::absolute(p).lexically_normal().string(); };
  for (const auto& root : o.data_roots) options.coordinator.paths.data_roots.push_back(absolute(root));
  if (!o.config_root.empty()) options.coordinator.paths.config_root = absolute(o.config_root);
  options.coordinator.paths.artifact_root = absolute(o.artifacts);
  return server::run_coordinator_until_signalled(options);
}

void add_coordinator_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<CoordinatorCommandOptions>();
  auto* cmd = app.add_subcommand("coordinator", "Run the coordinator (until Ctrl-C / SIGTERM)");
  add_coordinator_options(cmd, *o);
  cmd->callback([o, &exit_code] {
    try {
      exit_code = run_coordinator(*o);
    } catch (const std::exception& e) {
      std::cerr << "toda coordinator: " << e.what() << "\n";
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
