// `toda coordinator`: its flags (docs/operating.md, "Starting the
// coordinator") and the run until Ctrl-C / SIGTERM. The `toda` binary has it
// as a command; `toda-coordinator` (tools/coordinator_main.cpp) is the same
// with the flags at the top level, in a process that links no LibTorch.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "client/security_flags.h"

namespace toda::client {

struct CoordinatorCommandOptions {
  std::string listen = "127.0.0.1:50051";
  std::string db = "toda-coordinator.db";
  std::string artifacts = "toda-artifacts";
  int metrics_port = 9464;
  std::int64_t heartbeat_ms = 2000;
  int missed_heartbeats = 3;
  SecurityFlags security;
  std::string principals;
  std::vector<std::string> data_roots;
  std::string config_root;
  std::string metrics_host;
  std::string metrics_token_file;
  int max_watches = 16;
  std::int64_t restart_grace_ms = 30000;
  bool no_backfill = false;
};

// Adds the flags to `cmd`.
void add_coordinator_options(CLI::App* cmd, CoordinatorCommandOptions& o);
// Serves until a signal; the process's exit code.
int run_coordinator(const CoordinatorCommandOptions& o);
// `toda coordinator`.
void add_coordinator_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
