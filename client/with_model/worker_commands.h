// `toda worker trainer` and `toda worker augmenter`: the service's worker
// processes (worker/trainer_worker.h, worker/augment_worker.h). Each
// registers with the coordinator and runs assignments until SIGINT or
// SIGTERM, which lets the current assignment fail cleanly (so the
// coordinator requeues it) and deregisters.
//
//   toda worker trainer --coordinator HOST:PORT [--host ADDR] [--metrics-port P]
//                       [--config-root DIR] [--cuda-device N] [--check-parameters]
//                       [--bucket-mb MB] [--max-assignments N]
//   toda worker augmenter --coordinator HOST:PORT [--host ADDR] [--data-port P]
//                         [--metrics-port P] [--config-root DIR] [--threads N]
//                         [--max-assignments N]
//
// --metrics-port 0 picks a free port; without it no /metrics is served.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_worker_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
