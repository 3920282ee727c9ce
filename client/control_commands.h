// The control plane on the command line: `toda coordinator` runs the
// coordinator; `toda submit | list | status | describe | watch | cancel |
// resume | results | workers` talk to one, and so do the toolbox's `logs |
// retry | resubmit | delete | artifacts` (toolbox_commands.h), which
// add_control_commands adds too. Every control command takes `--coordinator ADDR`
// (default $TODA_COORDINATOR, else 127.0.0.1:50051) and `--json`, prints
// results on stdout and logs on stderr, and exits with:
//   0  success (`watch`: the experiment SUCCEEDED)
//   1  the coordinator refused the call (the gRPC status is printed), or
//      `watch` saw FAILED / CANCELLED
//   2  the coordinator cannot be reached (one line on stderr).
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

// Adds the subcommands to `app`; a handler runs when its subcommand is given
// and sets `exit_code`.
void add_control_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
