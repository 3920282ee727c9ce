// `toda augment`: runs a YAML augmentation pipeline (configs/augment/) on one
// sample and writes the result in its canonical byte form
// (augment/pipeline_sample_codec.h), so that any process, on any machine,
// can be checked to build the same bytes for (pipeline, seed, epoch, index).
//
//   toda augment --pipeline configs/augment/stage1_targetmix.yaml
//       --synthetic configs/benchmarks/synthetic_waymo_to_nuscenes.yaml
//       --seed 7 --epoch 0 --index 12 --out sample.bin    (one command line)
//
// Inputs (SampleSourceOptions, shared with `toda viz bev`):
//   --synthetic BENCH.yaml   primary = the source domain's frame (or the
//                            target's with --primary-domain target, for
//                            stage 2), partner = the target domain's,
//                            generated in-process (augment/data/synth), splits
//                            --split and --partner-split;
//   --primary / --partner FORMAT:ROOT[:SPLIT]   datasets on disk (kitti,
//                            nuscenes, waymo; SPLIT as `toda data info`).
// Frame i of the sample: --primary-frame / --partner-frame, or by default
// index mod the dataset's frame count (the reference pairs source[i mod N_s]
// with labelled target[i mod N_tl]). gt_sampling databases are built from
// the first --database-frames frames of --database (default: the partner's
// dataset, for --synthetic the target domain). --pseudo-labelled marks the
// primary's boxes as pseudo-labels; --gradient FILE gives its d(loss)/d(xyz)
// as raw little-endian float32, 3 per point, in point order.
//
// stdout: one JSON object (sizes, the bytes' fingerprint, the op trace).
// Exit code 1 with a message naming what failed on any bad input.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "augment/augment_pipeline.h"
#include "augment/data/frame.h"
#include "augment/pipeline_sample.h"

namespace toda::client {

struct SampleSourceOptions {
  std::string synthetic;  // benchmark config
  std::string split = "train";         // synthetic: the primary's split
  std::string partner_split;           // synthetic: the partner's split (default: split)
  std::string primary_domain = "source";  // synthetic: the primary's domain (source or target)
  std::string primary;    // FORMAT:ROOT[:SPLIT]
  std::string partner;
  std::string database;
  std::int64_t primary_frame = -1;  // -1: index mod frame count
  std::int64_t partner_frame = -1;
  int database_frames = 16;
  bool pseudo_labelled = false;
  std::string gradient;
};

// Adds the options above to `cmd`.
void add_sample_source_options(CLI::App* cmd, SampleSourceOptions& options);

struct LoadedSample {
  augment::SampleInputs inputs;            // partner set when available
  std::vector<data::Frame> database;       // when asked for
};

// Reads (or generates) the frames of sample `index`. `want_partner` and
// `want_database` say what the pipeline needs; asking for a partner that no
// option names throws std::invalid_argument. Dataset errors propagate as
// toda::data::DatasetError.
LoadedSample load_sample(const SampleSourceOptions& options, std::uint64_t index, bool want_partner,
                         bool want_database);

// The trace as JSON: one object per entry (op, input, applied, seed, sizes,
// and what the op drew: sectors, transform, lambda, rectangle).
nlohmann::json trace_json(const augment::PipelineConfig& config, const std::vector<augment::OpTrace>& trace);

void add_augment_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
