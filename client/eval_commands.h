// `toda eval ...`: score detections with the official metrics.
//   toda eval nuscenes --gt G.json --pred P.json [--json]
//   toda eval nuscenes --dataroot DIR [--version V] [--split S] --pred P.json
//   toda eval kitti --gt-labels DIR --pred DIR [--json]
// Results go to stdout (a readable table, or JSON with --json); a bad file
// is logged with its name and place and the command exits with 1.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

// Adds `eval nuscenes` and `eval kitti` to `app`; a handler runs when its
// subcommand is given and sets `exit_code`.
void add_eval_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
