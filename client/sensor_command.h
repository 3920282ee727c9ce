// `toda sensor infer`: a target LiDAR's sensor YAML from its unlabelled
// scans (augment/data/sensor_inference.h), for LiDAR distribution matching
// and the synthetic generator when no datasheet can be trusted.
//
//   toda sensor infer --format nuscenes data/nuscenes --split splits/train.txt
//       --out nuscenes_inferred.yaml --evidence nuscenes_inferred.png
//   (one command line)
//
// Reads up to --scans frames (default 20) spread evenly over the split,
// writes the sensor YAML (its comment lists every quantity's confidence and
// the ring-channel check), reads it back with parse_sensor_model, draws the
// evidence (client/sensor_evidence_plot.h) when asked, and prints a table of
// the estimates and confidences (JSON with --json). Exits 1 with the
// inference's error (too few scans, no beams, ...) on failure.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_sensor_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
