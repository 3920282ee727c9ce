// `toda run configs/experiments/<name>.yaml`: one whole TODA experiment in
// this process (worker/stages/experiment_runner.h): stage 1, pseudo-labels,
// stage 2, evaluation on the target val set, with progress on stderr,
// checkpoints and artifacts under the config's output_dir, and the results
// table (AP, NDS, KITTI AP_3D, closed gap, wall time) on stdout.
//
//   toda run CONFIG.yaml [CONFIG2.yaml ...] [--set key=value ...]
//            [--device cuda] [--out DIR] [--fresh] [--json]
//   toda run --table RESULTS.json ... [--source-only NAME --oracle NAME] [--json]
//
// Several configs run one after the other; a later run's closed gap uses the
// source-only and oracle rows of the same invocation when --source-only /
// --oracle name them (else the config's compare: files). --set overrides a
// dotted config key in every config ("stage1.epochs=2"); --out replaces
// output_dir (with several configs: DIR/<config file stem>). --fresh ignores completed
// stages and checkpoints. --table only formats results files written
// before. Errors are logged with their file and key and exit with 1.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_run_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
