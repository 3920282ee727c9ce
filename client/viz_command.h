// `toda viz bev`: a bird's-eye-view PNG of one sample (client/bev_render.h).
//
//   toda viz bev --synthetic configs/benchmarks/synthetic_waymo_to_nuscenes.yaml
//       --pipeline configs/augment/targetmix_always.yaml --color origin --out mix.png
//   (one command line)
//
// The sample is a file written by `toda augment` (--sample), or a frame read
// or generated as `toda augment` does (the same input options), optionally
// run through a pipeline (--pipeline, --seed, --epoch, --index). Without a
// pipeline the primary frame is drawn, or the partner with --show partner.
// With one, the result is drawn, and the sectors of the last TargetMix that
// mixed are drawn as wedges (--no-sectors turns them off).
// scripts/make-docs-images renders docs/images/ with it.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_viz_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
