// `toda train --config configs/train/<x>.yaml`: trains a detector in one
// process (worker/stages: train_config, frame_dataset, detector_trainer),
// with a progress bar on stderr, checkpoints and a JSONL log under the
// config's output_dir, evaluates on the val split after the last epoch (and
// every eval_every_epochs), writes <output_dir>/metrics.json and prints the
// val metrics table on stdout (JSON with --json).
//
//   toda train --config C.yaml [--device cuda] [--epochs N] [--out DIR]
//              [--train-root DIR] [--val-root DIR] [--train-limit N]
//              [--val-limit N] [--resume] [--json]
//
// Command-line paths are relative to the current folder; the config's to
// the config file. Errors (a bad config, an unreadable frame) are logged
// with their file and place and exit with 1.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_train_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
